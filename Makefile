# The two commands a fresh machine needs: `make demo` and `make test`.
# Both create .venv and install the project into it first.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
NETNS := tools/netns
DEMO_ARGS ?=
ifdef CONTROLLER
DEMO_ARGS += --controller $(CONTROLLER)
endif
ifdef SCENARIO
DEMO_ARGS += --scenario $(SCENARIO)
endif
ifdef OUT
DEMO_ARGS += --out $(OUT)
endif

.PHONY: demo test bench soak lint lcmtypes spy-jar clean table1 table1-b table1-quick

$(STAMP): pyproject.toml
	@echo "make: creating $(VENV) and installing the project into it (a minute or more the first time)"
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -e '.[test,cluster]'
	touch $(STAMP)
	@echo "make: installed into $(VENV)"

# The robot walking in simulation under the daemon, two processes over LCM in a
# private network namespace (falls back to one process over memq:// without).
demo: $(STAMP)
	@if $(NETNS) --check; then \
	  $(NETNS) $(PY) -m lddaemon.harness.demo $(DEMO_ARGS); \
	else \
	  echo "network namespaces unavailable: running the demo in one process over memq://"; \
	  $(PY) -m lddaemon.harness.demo --memq $(DEMO_ARGS); \
	fi

test: $(STAMP)
	$(NETNS) $(PY) -m pytest -q

bench: $(STAMP)
	$(NETNS) $(PY) tools/bench.py

# Soak (issue 17 item 8): the robot walks back and forth in real time, two processes, for
# 30 minutes by default; out/soak/<UTC>/soak.json. `SOAK_ARGS='--duration 300'` for another
# length (docs/faults.md, "Soak").
SOAK_ARGS ?=
soak: $(STAMP)
	$(NETNS) $(PY) -m lddaemon.harness.soak $(SOAK_ARGS)

# Table I a) (tools/table1.py, a campaign on every core; `TABLE1_ARGS=--resume` continues
# an interrupted one, `TABLE1_ARGS='--scheduler tcp://HOST:8786'` runs it on a Dask cluster):
# out/table1.{jsonl,json,md}, out/table1_pass_rate.png, out/table1_heatmap.png.
TABLE1_ARGS ?=
QUICK := --controllers HG-PD MG-F/ID LG-F/ID LG-ID --heights 2 4 6 --repeats 2 --no-flat
table1: $(STAMP)
	nice -n 10 $(PY) tools/table1.py $(TABLE1_ARGS)

# Table I b) in spirit: the daemon's model wrong on purpose, 2/4/6/7 cm, 10 seeds: out/table1_b.*
table1-b: $(STAMP)
	nice -n 10 $(PY) tools/table1.py --panel b $(TABLE1_ARGS)

# 4 controllers x 3 heights x 2 seeds (24 runs): out/table1_quick.*
table1-quick: $(STAMP)
	nice -n 10 $(PY) tools/table1.py $(QUICK) --out out/table1_quick.json $(TABLE1_ARGS)

lint: $(STAMP)
	$(PY) -m ruff check .

lcmtypes: $(STAMP)
	$(PY) tools/gen_lcmtypes.py

clean:
	rm -rf $(VENV) out
