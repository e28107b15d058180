/* Test fixture: a C program this project did not generate the runtime for.
 *
 * Subscribes to a channel as ldlcm_robot_command_t (bindings from `lcm-gen -c`,
 * linked against the lcm wheel's liblcm), prints "ready", then prints the
 * first message received, one field per line as "name v0 v1 ..." (doubles
 * with %.17g, so they round-trip exactly), and exits 0. Exits 2 when nothing
 * arrives within the timeout, 1 on setup errors.
 *
 *   c_command_subscriber URL CHANNEL [TIMEOUT_MS]
 */
#include <stdio.h>
#include <stdlib.h>

#include <lcm/lcm.h>

#include "ldlcm_robot_command_t.h"

static int received = 0;

static void print_doubles(const char *name, const double *v, int n)
{
    printf("%s", name);
    for (int i = 0; i < n; i++)
        printf(" %.17g", v[i]);
    printf("\n");
}

static void print_int8s(const char *name, const int8_t *v, int n)
{
    printf("%s", name);
    for (int i = 0; i < n; i++)
        printf(" %d", v[i]);
    printf("\n");
}

static void on_command(const lcm_recv_buf_t *rbuf, const char *channel,
                       const ldlcm_robot_command_t *msg, void *user)
{
    (void) rbuf;
    (void) user;
    if (received)
        return;
    received = 1;
    printf("channel %s\n", channel);
    printf("utime %lld\n", (long long) msg->utime);
    printf("seq %lld\n", (long long) msg->seq);
    printf("session %lld\n", (long long) msg->session);
    printf("state_seq %lld\n", (long long) msg->state_seq);
    printf("state_utime %lld\n", (long long) msg->state_utime);
    printf("reenable %d\n", msg->reenable);
    print_int8s("servo_type", msg->servo_type, 12);
    print_doubles("q_d", msg->q_d, 12);
    print_doubles("qd_d", msg->qd_d, 12);
    print_doubles("ff_d", msg->ff_d, 12);
    print_doubles("k", msg->k, 12);
    print_doubles("b", msg->b, 12);
    print_doubles("tau_d", msg->tau_d, 12);
    print_doubles("tau_min", msg->tau_min, 12);
    print_doubles("tau_max", msg->tau_max, 12);
    print_int8s("leg_mode", msg->leg_mode, 4);
    /* [leg][joint][component], flattened in C (row-major) order. */
    print_doubles("force_gain", &msg->force_gain[0][0][0], 4 * 3 * 3);
    print_doubles("f_d", &msg->f_d[0][0], 4 * 3);
    fflush(stdout);
}

int main(int argc, char **argv)
{
    if (argc < 3) {
        fprintf(stderr, "usage: %s URL CHANNEL [TIMEOUT_MS]\n", argv[0]);
        return 1;
    }
    int timeout_ms = argc > 3 ? atoi(argv[3]) : 5000;
    lcm_t *lcm = lcm_create(argv[1]);
    if (!lcm) {
        fprintf(stderr, "lcm_create(%s) failed\n", argv[1]);
        return 1;
    }
    ldlcm_robot_command_t_subscribe(lcm, argv[2], on_command, NULL);
    printf("ready\n");
    fflush(stdout);
    int waited = 0;
    while (!received && waited < timeout_ms) {
        int r = lcm_handle_timeout(lcm, 100);
        if (r < 0)
            break;
        if (r == 0)
            waited += 100;
    }
    lcm_destroy(lcm);
    return received ? 0 : 2;
}
