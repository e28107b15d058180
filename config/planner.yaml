# Crawl planner parameters: PlannerConfig (lddaemon/planning/params.py).
# Paper section IV.B; choices and their reasons in docs/planning.md.
# The paper gives no numbers for LittleDog; these are ours.
m_s: 0.012           # [m] static stability margin (paper m_s)
g: 0.08              # [s] margin/sway gain (paper g): m = m_s - g|v_x| is 0 at 0.15 m/s
step_length: 0.08    # [m] foot advance per crawl cycle
stance_length: 0.20  # [m] front-hind foot distance of the nominal rectangle (hips at +-0.101)
stance_width: 0.15   # [m] left-right foot distance (hip_ry joints at +-0.0596)
lateral_step_length: 0.04  # [m] sideways advance per crawl cycle (holonomic steps near a goal)
turn_step_deg: 16.0  # [deg] yaw per crawl cycle (8 deg per pair)
turn_toward_goal_m: 0.15  # [m] farther from a goal the robot faces it and walks forward
horizon_pairs: 3     # pairs planned at each lift-off; the last closes into a square stance
drift_step_m: 0.01   # [m] most by which the drift correction moves per replanning (one per step)
drift_turn_deg: 1.0  # [deg] most by which it turns per replanning
stance_measured_max_m: 0.01  # [m] a stance foot measured within this of its reference stands there; farther off it keeps its foothold
swing_aim_max_m: 0.005  # [m] most a swing foot's target moves to aim it from the estimated trunk (8: 6 mm error, 15: a fall in 1 of 4)
trunk_height: 0.12   # [m] trunk origin above the mean foot-centre height (knees bent; 0.14-0.15 left too little reach into rock valleys and tracked worse)
trunk_tilt_gain: 1.0  # the trunk's pitch and roll follow the plane of the stance feet (0: level)
max_trunk_tilt_deg: 15.0  # [deg] at most: front and hind legs within 1.5 cm of their flat length over an 8 cm barrier; at 25 deg the hind hips sank 4 cm and a hind shank met the floor
swing_min_duration: 0.15      # [s] shortest swing of one leg
swing_max_accel: 0.0          # [m/s^2] most a swing foot accelerates along each axis, a swing that lifts high or steps far getting more time; 0: off (70 measured: no more passes, the blocks board's foothold error 8.2 -> 5.2 mm, but the step LG-F/ID 9 -> 7 of 10; docs/planning.md, "Swing time")
four_leg_min_duration: 0.05   # [s] shortest four-leg support between pairs
load_transfer_s: 0.0          # [s] four-leg support added inside each pair, and the ramp of a foot's load after touch-down and before lift-off; 0: the paper's split, the load switched in one tick (0.04 measured: no more passes, slope_15 worse; docs/planning.md, "Load transfer")
start_stop_min_duration: 0.2  # [s] shortest start / stop segment
swing_clearance: 0.025        # [m] foot sphere above the terrain hull while moving horizontally
swing_lift_fraction: 0.3      # fraction of a swing spent lifting (same for lowering), over perceived relief
swing_lift_fraction_flat: 0.45  # the same where the map shows flat ground (swing_flat_relief) and no pit: gentler lift and descent (docs/planning.md, "Swing policy": Table I's 5 cm LG-F/ID 1 -> 6 of 10)
swing_move_delay: 0.5         # 0.5: start moving when half lifted (1.0: lift fully first; slower, worse on the course)
swing_move_delay_relief: 0.75 # over perceived relief: more vertical (LG-F/ID, seeds 0-2: step 0 -> 2, slope 2 -> 3 of 3; on flat-mapped course and box_3cm 0.75 lost 2 of 6)
swing_relief: 0.01            # [m] relief under a swing (end heights, hull above the chord) beyond which it counts
swing_step_height: 0.05        # [m] least swing top above the higher end where the map shows no relief: the margin for unperceived obstacles (docs/planning.md, "Swing policy"; 0: off)
swing_flat_relief: 0.003       # [m] perceived relief under a swing up to which the map counts as flat (its noise) for swing_step_height
terrain_profile_samples: 33   # samples of the terrain profile under a swing
foothold_search_radius: 0.03  # [m] search radius around the nominal foothold
foothold_search_step: 0.005   # [m] candidate grid spacing
foothold_search_along: 0.10   # [m] a band of candidates (spacing 1 cm) this far ahead and behind: past a 15 cm gap, off an edge
foot_patch_radius: 0.0075     # [m] half-size of the square patch for roughness and edge measures: about the foothold error on relief (6-8 mm); 0.015 kept the feet off most of a 6 cm block's top and the blocks board passed 21 of 40 against 35 (docs/planning.md, "The foot patch")
w_slope: 1.0         # cost per unit slope [1/(m/m)]
w_roughness: 200.0   # cost per metre of roughness (1 mm -> 0.2)
w_edge: 100.0        # cost per metre of height change in the patch (1 cm -> 1)
w_distance: 20.0     # cost per metre from the nominal foothold (1 cm -> 0.2)
max_foothold_cost: 3.0  # candidates costing more are rejected
shank_clearance: 0.005  # [m] a stance leg's lower leg at least this far above the height map (off step edges)
