/*
 * The C interface exercised from C, as a flight framework would use it:
 *
 *  1. the 6-joint example system built from plain arrays;
 *  2. the configurations of golden.h (written by the Rust side from the
 *     core's own evaluation) evaluated and compared to 1e-12, with the
 *     resolved rates both ways;
 *  3. the margin monitor on a sample sequence;
 *  4. the executive's tick loop against a stand-in vehicle that integrates
 *     the commanded joint rates, for a short path;
 *  5. the status codes of invalid models, configurations and non-finite
 *     inputs.
 *
 * Exit status 0 when every check passed; each failure prints one line.
 * Built with -std=c11 -Wall -Wextra -Werror -pedantic by tests/c_program.rs
 * (host, run) and for thumbv7em-none-eabihf (compiled and linked only).
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "dsguard.h"
#include "golden.h"

static int checks;
static int failures;

static void check(int ok, const char *what, int line)
{
    checks++;
    if (!ok) {
        failures++;
        printf("FAIL line %d: %s\n", line, what);
    }
}
#define CHECK(cond) check((cond) != 0, #cond, __LINE__)

/* |a - b| <= 1e-12 max(1, |b|) */
static int close12(double a, double b)
{
    double scale = fabs(b) > 1.0 ? fabs(b) : 1.0;
    return fabs(a - b) <= 1e-12 * scale;
}

static int all_close12(const double *a, const double *b, int n)
{
    int i;
    for (i = 0; i < n; i++) {
        if (!close12(a[i], b[i])) {
            printf("  element %d: %.17g vs golden %.17g\n", i, a[i], b[i]);
            return 0;
        }
    }
    return 1;
}

/* caller-owned storage, sized by the header's bounds */
static _Alignas(DSGUARD_STORAGE_ALIGN) unsigned char model_mem[DSGUARD_MODEL6_STORAGE_BYTES];
static _Alignas(DSGUARD_STORAGE_ALIGN) unsigned char bad_model_mem[DSGUARD_MODEL6_STORAGE_BYTES];
static _Alignas(DSGUARD_STORAGE_ALIGN) unsigned char ws_mem[DSGUARD_WORKSPACE6_STORAGE_BYTES];
static _Alignas(DSGUARD_STORAGE_ALIGN) unsigned char margin_mem[DSGUARD_MARGIN_STORAGE_BYTES];
static _Alignas(DSGUARD_STORAGE_ALIGN) unsigned char exec_mem[DSGUARD_EXEC6_STORAGE_BYTES];

static void set_diag(double m[9], double a, double b, double c)
{
    memset(m, 0, 9 * sizeof m[0]);
    m[0] = a;
    m[4] = b;
    m[8] = c;
}

static void set_identity(double m[9])
{
    set_diag(m, 1.0, 1.0, 1.0);
}

static void set3(double v[3], double x, double y, double z)
{
    v[0] = x;
    v[1] = y;
    v[2] = z;
}

/* slender rod of radius 0.05 m along axis 0 (x) or 2 (z) */
static void rod(double m[9], double mass, double len, int axis)
{
    double r2 = 0.05 * 0.05;
    double t = mass * (3.0 * r2 + len * len) / 12.0;
    double a = 0.5 * mass * r2;
    if (axis == 0) {
        set_diag(m, a, t, t);
    } else {
        set_diag(m, t, t, a);
    }
}

/* The spatial 6-joint example: yaw, pitch, pitch arm and a roll-pitch-roll
 * wrist on a 500 kg base (the numbers of robots/spatial6.urdf). */
static void spatial6(DsguardModel6Params *p)
{
    static const double axes[6][3] = {
        {0, 0, 1}, {0, 1, 0}, {0, 1, 0}, {1, 0, 0}, {0, 1, 0}, {1, 0, 0}};
    static const double origins[6][3] = {
        {0.3, 0.2, 0.7}, {0, 0, 0.3}, {1.4, 0, 0}, {1.2, 0, 0}, {0, 0, 0}, {0, 0, 0}};
    static const double masses[6] = {15.0, 30.0, 22.0, 4.0, 4.0, 3.0};
    static const double coms[6][3] = {
        {0, 0, 0.15}, {0.7, 0, 0}, {0.6, 0, 0.02}, {0.05, 0, 0}, {0.08, 0.01, 0}, {0.12, 0, 0}};
    static const double base_inertia[9] = {80.0, 2.0, -1.5, 2.0, 95.0, 0.0, -1.5, 0.0, 70.0};
    int k;

    memset(p, 0, sizeof *p);
    p->base.mass = 500.0;
    set3(p->base.com, 0.02, -0.01, 0.0);
    memcpy(p->base.inertia, base_inertia, sizeof base_inertia);
    for (k = 0; k < 6; k++) {
        memcpy(p->joints[k].origin, origins[k], sizeof origins[k]);
        set_identity(p->joints[k].rot);
        memcpy(p->joints[k].axis, axes[k], sizeof axes[k]);
        p->links[k].mass = masses[k];
        memcpy(p->links[k].com, coms[k], sizeof coms[k]);
    }
    rod(p->links[0].inertia, 15.0, 0.3, 2);
    rod(p->links[1].inertia, 30.0, 1.4, 0);
    rod(p->links[2].inertia, 22.0, 1.2, 0);
    set_diag(p->links[3].inertia, 0.02, 0.015, 0.015);
    set_diag(p->links[4].inertia, 0.012, 0.02, 0.018);
    set_diag(p->links[5].inertia, 0.01, 0.016, 0.016);
    set3(p->ee_point, 0.25, 0.0, 0.0);
    set_identity(p->ee_rot);
}

static const DsguardModel6 *build_model(void)
{
    DsguardModel6Params p;
    DsguardModel6 *model = NULL;
    DsguardDetail detail;
    double mass = 0.0;

    CHECK(dsguard_model6_size() <= sizeof model_mem);
    CHECK(dsguard_model6_align() <= DSGUARD_STORAGE_ALIGN);
    spatial6(&p);
    CHECK(dsguard_model6_init(model_mem, sizeof model_mem, &p, &model, &detail) ==
          DSGUARD_STATUS_OK);
    CHECK(model == (DsguardModel6 *)(void *)model_mem);
    CHECK(detail.part == DSGUARD_PART_NONE && detail.fault == DSGUARD_FAULT_NONE);
    CHECK(dsguard_model6_total_mass(model, &mass) == DSGUARD_STATUS_OK);
    CHECK(close12(mass, golden_total_mass));
    return model;
}

static void golden_configurations(const DsguardModel6 *model, DsguardWorkspace6 *ws)
{
    int i;
    for (i = 0; i < GOLDEN_N; i++) {
        DsguardEval6 e;
        double qdot[6], omega0[3], twist[6];
        DsguardStatus st;

        CHECK(dsguard_eval6(model, ws, golden_q[i], &e, NULL) == DSGUARD_STATUS_OK);
        CHECK(close12(e.s, golden_s[i]));
        CHECK(close12(e.det_jstar, golden_det_jstar[i]));
        CHECK(close12(e.det_d, golden_det_d[i]));
        CHECK(close12(e.sigma_min, golden_sigma_min[i]));
        CHECK(all_close12(e.jstar, golden_jstar[i], 36));
        CHECK(all_close12(e.d, golden_d[i], 9));
        CHECK(all_close12(e.dq, golden_dq[i], 18));
        CHECK(all_close12(e.p_e, golden_p_e[i], 3));

        st = dsguard_resolved_rates6(ws, golden_quat, golden_h, golden_twist, qdot, omega0);
        CHECK(st == golden_rates_status[i]);
        if (st == DSGUARD_STATUS_OK) {
            CHECK(all_close12(qdot, golden_qdot[i], 6));
            CHECK(all_close12(omega0, golden_omega0[i], 3));
            /* and back: the forward map returns the commanded twist */
            CHECK(dsguard_ee_twist6(ws, golden_quat, golden_h, qdot, twist) ==
                  DSGUARD_STATUS_OK);
            CHECK(all_close12(twist, golden_twist, 6));
        }
    }
    printf("golden: %d configurations compared to 1e-12\n", GOLDEN_N);
}

static void margin_sequence(void)
{
    DsguardMarginParams mp;
    DsguardMargin *m = NULL;
    DsguardAssessment a;
    const double qdot[6] = {0.1, -0.1, 0.1, 0.0, 0.0, 0.0};
    const double decel[6] = {1.0, 1.0, 1.0, 1.0, 1.0, 1.0};
    int i;

    CHECK(dsguard_margin_size() <= sizeof margin_mem);
    CHECK(dsguard_margin_params_default(golden_margin_s0, golden_margin_dt, &mp) ==
          DSGUARD_STATUS_OK);
    CHECK(dsguard_margin_init(margin_mem, sizeof margin_mem, &mp, &m, NULL) == DSGUARD_STATUS_OK);
    for (i = 0; i < GOLDEN_MARGIN_N; i++) {
        CHECK(dsguard_margin_update(m, golden_margin_s[i], golden_margin_dt, qdot, decel, 6, &a,
                                    NULL) == DSGUARD_STATUS_OK);
        CHECK(close12(a.margin, golden_margin_margin[i]));
        CHECK(close12(a.s_rate, golden_margin_rate[i]));
        CHECK(close12(a.margin_after_stop, golden_margin_after_stop[i]));
        CHECK(a.state == golden_margin_state[i]);
        CHECK(a.stop_required == golden_margin_stop[i]);
        CHECK(a.rejected == DSGUARD_REJECTION_NONE);
    }
    /* a NaN sample is rejected with the defined reaction, not an error */
    CHECK(dsguard_margin_update(m, NAN, golden_margin_dt, qdot, decel, 6, &a, NULL) ==
          DSGUARD_STATUS_OK);
    CHECK(a.rejected == DSGUARD_REJECTION_NON_FINITE_S && a.stop_required == 1);
    CHECK(dsguard_margin_reset(m) == DSGUARD_STATUS_OK);
    printf("margin: %d samples compared to 1e-12\n", GOLDEN_MARGIN_N);
}

/* The stand-in vehicle: joints follow the commanded rates exactly, the base
 * stays at the identity attitude. */
typedef struct {
    double q[6];
    double qdot[6];
    uint64_t seq;
    uint64_t t_ns;
} Vehicle;

static void sense(const Vehicle *v, DsguardVehicleState *s)
{
    memset(s, 0, sizeof *s);
    s->seq = v->seq;
    s->t_ns = v->t_ns;
    s->t_att_ns = v->t_ns;
    s->n_joints = 6;
    s->flags = DSGUARD_STATE_FREE_FLOATING;
    memcpy(s->q, v->q, sizeof v->q);
    memcpy(s->qdot, v->qdot, sizeof v->qdot);
    s->quat_wxyz[0] = 1.0;
}

/* the tick's input: the framework's time and the one state it received */
static void tick_input(const Vehicle *v, DsguardTickInput *in)
{
    memset(in, 0, sizeof *in);
    in->now_ns = v->t_ns;
    in->clock_valid = 1;
    in->n_states = 1;
    sense(v, &in->states[0]);
}

static void actuate(Vehicle *v, const DsguardJointRateCmd *cmd, double dt)
{
    int k;
    for (k = 0; k < 6; k++) {
        v->qdot[k] = cmd->qdot[k];
        v->q[k] += cmd->qdot[k] * dt;
    }
}

static DsguardLimits6 limits6(double v_max, double a_max, double decel)
{
    DsguardLimits6 l;
    int k;
    for (k = 0; k < 6; k++) {
        l.q_min[k] = -3.0;
        l.q_max[k] = 3.0;
        l.v_max[k] = v_max;
        l.a_max[k] = a_max;
        l.decel[k] = decel;
    }
    return l;
}

static void tick_loop(const DsguardModel6 *model, DsguardWorkspace6 *ws)
{
    const uint64_t period_ns = 10000000u; /* 100 Hz */
    const double dt = 1e-2;
    DsguardLimits6 lim = limits6(0.5, 1.0, 1.0);
    DsguardMarginParams mp;
    DsguardExecConfig6 cfg;
    DsguardExec6 *exec = NULL;
    DsguardPathSpec path;
    DsguardTickInput in;
    DsguardTickOutput out;
    DsguardEval6 e;
    Vehicle v = {{0.2, 0.5, -1.0, 0.3, 0.8, 0.1}, {0}, 0, 1000000000u};
    int tick, completed = 0, aborts = 0, tm_ok = 1, cmd_ok = 1, ticks = 0;
    double s_min_margin = INFINITY;
    double r_start[3] = {0, 0, 0};

    CHECK(dsguard_exec6_size() <= sizeof exec_mem);
    /* guard the side S starts on, at a tenth of its value */
    CHECK(dsguard_eval6(model, ws, v.q, &e, NULL) == DSGUARD_STATUS_OK);
    CHECK(dsguard_margin_params_default(0.1 * e.s, dt, &mp) == DSGUARD_STATUS_OK);
    CHECK(dsguard_exec6_config_default(period_ns, &lim, &mp, &cfg, NULL) == DSGUARD_STATUS_OK);
    CHECK(dsguard_exec6_init(exec_mem, sizeof exec_mem, model, &cfg, &exec, NULL) ==
          DSGUARD_STATUS_OK);

    memset(&path, 0, sizeof path);
    set3(path.delta_r, 0.05, 0.0, 0.0);
    set3(path.bulge, 0.0, 0.0, 1.0);
    path.t_f = 2.0;
    CHECK(dsguard_exec6_request_start(exec, &path, NULL) == DSGUARD_STATUS_OK);

    /* the periodic task: read sensors, tick, write the command, publish */
    for (tick = 0; tick < 1000; tick++) {
        int k;
        tick_input(&v, &in);
        if (dsguard_exec6_tick(exec, &in, &out) != DSGUARD_STATUS_OK) {
            CHECK(!"tick status");
            break;
        }
        ticks++;
        if (tick == 0) {
            memcpy(r_start, out.telemetry.r_e, sizeof r_start);
        }
        tm_ok &= out.telemetry_valid == 1 && out.telemetry.tick == (uint64_t)tick &&
                 out.telemetry.exec_mode == out.mode;
        cmd_ok &= out.cmd_valid == 1 && out.cmd.state_seq == v.seq && out.cmd.n_joints == 6;
        /* the tick sees no clock but now_ns: no execution time */
        tm_ok &= out.telemetry.exec_ns == 0;
        for (k = 0; k < (int)out.n_events; k++) {
            completed += out.events[k].kind == 5;
            aborts += out.events[k].kind == 1;
        }
        if (out.assessment_valid && out.assessment.margin < s_min_margin) {
            s_min_margin = out.assessment.margin;
        }
        actuate(&v, &out.cmd, dt);
        v.seq++;
        v.t_ns += period_ns;
        if (out.mode == DSGUARD_MODE_DONE || out.mode == DSGUARD_MODE_FAULT) {
            break;
        }
    }
    CHECK(out.mode == DSGUARD_MODE_DONE);
    CHECK(out.telemetry.fault_code == 0);
    CHECK(tm_ok && cmd_ok);
    CHECK(completed == 1 && aborts == 0);
    CHECK(s_min_margin > 0.0);
    /* the end-effector moved by the path's 5 cm in x, within the completion tolerance */
    CHECK(fabs(out.telemetry.r_e[0] - r_start[0] - 0.05) < 0.011);
    CHECK(fabs(out.telemetry.r_e[1] - r_start[1]) < 0.011);
    CHECK(fabs(out.telemetry.r_e[2] - r_start[2]) < 0.011);
    printf("tick loop: mode %u after %d ticks, %d completed event(s), S = %.6g, S0 = %.6g, "
           "smallest margin %.6g\n",
           (unsigned)out.mode, ticks, completed, out.telemetry.s, out.telemetry.s0, s_min_margin);

    /* an abort request latches a fault, reported once as an ABORT event */
    CHECK(dsguard_exec6_request_abort(exec, 42) == DSGUARD_STATUS_OK);
    tick_input(&v, &in);
    CHECK(dsguard_exec6_tick(exec, &in, &out) == DSGUARD_STATUS_OK);
    CHECK(out.mode == DSGUARD_MODE_FAULT && out.n_events >= 1 && out.events[0].kind == 1 &&
          out.events[0].values[0] == 42.0);
}

static void invalid_inputs(const DsguardModel6 *model, DsguardWorkspace6 *ws)
{
    DsguardModel6Params p;
    DsguardModel6 *bad = NULL;
    DsguardDetail d;
    DsguardEval6 e;
    double q[6] = {0.3, -0.7, 1.1, 0.4, -0.9, 0.6};
    double qdot[6], twist[6] = {0.01, 0, 0, 0, 0, 0};
    const double h[3] = {0, 0, 0};
    double quat[4] = {1, 0, 0, 0};
    int cases = 0;

    /* invalid models: status, part, 1-based index, fault, value */
    spatial6(&p);
    p.links[2].mass = -1.0;
    CHECK(dsguard_model6_init(bad_model_mem, sizeof bad_model_mem, &p, &bad, &d) ==
          DSGUARD_STATUS_INVALID_MODEL);
    CHECK(d.part == DSGUARD_PART_LINK && d.index == 3 && d.fault == DSGUARD_FAULT_NON_POSITIVE_MASS &&
          d.value == -1.0);
    cases++;

    spatial6(&p);
    set3(p.joints[1].axis, 0.0, 2.0, 0.0);
    CHECK(dsguard_model6_init(bad_model_mem, sizeof bad_model_mem, &p, &bad, &d) ==
          DSGUARD_STATUS_INVALID_MODEL);
    CHECK(d.part == DSGUARD_PART_JOINT && d.index == 2 && d.fault == DSGUARD_FAULT_AXIS_NOT_UNIT &&
          close12(d.value, 2.0));
    cases++;

    spatial6(&p);
    p.base.inertia[4] = NAN;
    CHECK(dsguard_model6_init(bad_model_mem, sizeof bad_model_mem, &p, &bad, &d) ==
          DSGUARD_STATUS_INVALID_MODEL);
    CHECK(d.part == DSGUARD_PART_BASE && d.index == 0 && d.fault == DSGUARD_FAULT_NON_FINITE);
    cases++;

    spatial6(&p);
    set_diag(p.links[4].inertia, 0.01, 0.01, 0.05);
    CHECK(dsguard_model6_init(bad_model_mem, sizeof bad_model_mem, &p, &bad, &d) ==
          DSGUARD_STATUS_INVALID_MODEL);
    CHECK(d.part == DSGUARD_PART_LINK && d.index == 5 && d.fault == DSGUARD_FAULT_INERTIA_TRIANGLE);
    cases++;

    spatial6(&p);
    set_diag(p.ee_rot, 1.0, 1.0, -1.0);
    CHECK(dsguard_model6_init(bad_model_mem, sizeof bad_model_mem, &p, &bad, &d) ==
          DSGUARD_STATUS_INVALID_MODEL);
    CHECK(d.part == DSGUARD_PART_END_EFFECTOR && d.fault == DSGUARD_FAULT_NOT_ROTATION);
    cases++;

    spatial6(&p);
    p.joints[5].origin[0] = 1e31;
    CHECK(dsguard_model6_init(bad_model_mem, sizeof bad_model_mem, &p, &bad, &d) ==
          DSGUARD_STATUS_INVALID_MODEL);
    CHECK(d.part == DSGUARD_PART_JOINT && d.index == 6 && d.fault == DSGUARD_FAULT_LENGTH_OUT_OF_RANGE &&
          d.value == 1e31);
    cases++;

    /* storage and pointers */
    spatial6(&p);
    CHECK(dsguard_model6_init(bad_model_mem, dsguard_model6_size() - 1, &p, &bad, NULL) ==
          DSGUARD_STATUS_STORAGE_TOO_SMALL);
    CHECK(dsguard_model6_init(bad_model_mem + 1, sizeof bad_model_mem - 1, &p, &bad, NULL) ==
          DSGUARD_STATUS_STORAGE_MISALIGNED);
    CHECK(dsguard_model6_init(NULL, sizeof bad_model_mem, &p, &bad, NULL) ==
          DSGUARD_STATUS_NULL_POINTER);
    CHECK(dsguard_model6_init(bad_model_mem, sizeof bad_model_mem, NULL, &bad, NULL) ==
          DSGUARD_STATUS_NULL_POINTER);
    CHECK(dsguard_eval6(model, ws, NULL, &e, NULL) == DSGUARD_STATUS_NULL_POINTER);
    cases += 5;

    /* non-finite joint angle: its 1-based index; the workspace is then unevaluated */
    q[3] = NAN;
    CHECK(dsguard_eval6(model, ws, q, &e, &d) == DSGUARD_STATUS_NON_FINITE_INPUT);
    CHECK(d.part == DSGUARD_PART_INPUT && d.index == 4 && d.fault == DSGUARD_FAULT_NON_FINITE);
    CHECK(dsguard_resolved_rates6(ws, quat, h, twist, qdot, NULL) ==
          DSGUARD_STATUS_NOT_EVALUATED);
    q[3] = 0.4;
    CHECK(dsguard_eval6(model, ws, q, &e, NULL) == DSGUARD_STATUS_OK);
    cases += 2;

    /* non-finite twist, momentum, rates; a quaternion that is not unit */
    twist[2] = INFINITY;
    CHECK(dsguard_resolved_rates6(ws, quat, h, twist, qdot, NULL) ==
          DSGUARD_STATUS_NON_FINITE_INPUT);
    twist[2] = 0.0;
    quat[0] = 2.0;
    CHECK(dsguard_resolved_rates6(ws, quat, h, twist, qdot, NULL) ==
          DSGUARD_STATUS_NOT_UNIT_QUATERNION);
    quat[0] = NAN;
    CHECK(dsguard_resolved_rates6(ws, quat, h, twist, qdot, NULL) ==
          DSGUARD_STATUS_NON_FINITE_INPUT);
    quat[0] = 1.0;
    qdot[0] = NAN;
    CHECK(dsguard_ee_twist6(ws, quat, h, qdot, twist) == DSGUARD_STATUS_NON_FINITE_INPUT);
    cases += 4;

    /* margin parameters and arguments */
    {
        DsguardMarginParams mp;
        DsguardMargin *m = NULL;
        DsguardAssessment a;
        double rates[6] = {0.1, 0, 0, 0, 0, 0};
        const double decel[6] = {1, 1, 1, 1, 1, 1};
        CHECK(dsguard_margin_params_default(NAN, 0.01, &mp) == DSGUARD_STATUS_OK);
        CHECK(dsguard_margin_init(margin_mem, sizeof margin_mem, &mp, &m, &d) ==
              DSGUARD_STATUS_INVALID_MARGIN);
        CHECK(d.part == DSGUARD_PART_MARGIN && d.fault == DSGUARD_FAULT_BAD_S0);
        CHECK(dsguard_margin_params_default(1.0, 0.01, &mp) == DSGUARD_STATUS_OK);
        mp.caution = 0.05; /* below the hysteresis */
        CHECK(dsguard_margin_init(margin_mem, sizeof margin_mem, &mp, &m, &d) ==
              DSGUARD_STATUS_INVALID_MARGIN);
        CHECK(d.fault == DSGUARD_FAULT_BAD_BAND);
        mp.caution = 0.5;
        CHECK(dsguard_margin_init(margin_mem, sizeof margin_mem, &mp, &m, NULL) ==
              DSGUARD_STATUS_OK);
        rates[2] = NAN;
        CHECK(dsguard_margin_update(m, 5.0, 0.01, rates, decel, 6, &a, &d) ==
              DSGUARD_STATUS_INVALID_JOINT_ARGUMENT);
        CHECK(d.part == DSGUARD_PART_JOINT && d.index == 3 && d.fault == DSGUARD_FAULT_BAD_JOINT);
        rates[2] = 0.0;
        CHECK(dsguard_margin_update(m, 5.0, 0.01, rates, decel, 7, &a, NULL) ==
              DSGUARD_STATUS_INVALID_ARGUMENT);
        cases += 4;
    }

    /* executive configuration, path and tick arguments */
    {
        DsguardLimits6 lim = limits6(0.5, 1.0, 1.0);
        DsguardMarginParams mp;
        DsguardExecConfig6 cfg;
        DsguardExec6 *exec = NULL;
        DsguardPathSpec path;
        DsguardTickInput in;
        DsguardTickOutput out;
        CHECK(dsguard_margin_params_default(1.0, 0.01, &mp) == DSGUARD_STATUS_OK);
        CHECK(dsguard_exec6_config_default(10000000u, &lim, &mp, &cfg, NULL) ==
              DSGUARD_STATUS_OK);
        cfg.limits.v_max[2] = 0.0;
        CHECK(dsguard_exec6_init(exec_mem, sizeof exec_mem, model, &cfg, &exec, &d) ==
              DSGUARD_STATUS_INVALID_CONFIG);
        CHECK(d.part == DSGUARD_PART_JOINT && d.index == 3 && d.fault == DSGUARD_FAULT_RATE_LIMIT);
        cfg.limits.v_max[2] = 0.5;
        cfg.kp_pos = NAN;
        CHECK(dsguard_exec6_init(exec_mem, sizeof exec_mem, model, &cfg, &exec, &d) ==
              DSGUARD_STATUS_INVALID_CONFIG);
        CHECK(d.part == DSGUARD_PART_CONFIG && d.fault == DSGUARD_FAULT_GAIN);
        cfg.kp_pos = 2.0;
        cfg.period_ns = 0;
        CHECK(dsguard_exec6_init(exec_mem, sizeof exec_mem, model, &cfg, &exec, &d) ==
              DSGUARD_STATUS_INVALID_CONFIG);
        CHECK(d.fault == DSGUARD_FAULT_PERIOD);
        cfg.period_ns = 10000000u;
        CHECK(dsguard_exec6_init(exec_mem, sizeof exec_mem, model, &cfg, &exec, NULL) ==
              DSGUARD_STATUS_OK);
        memset(&path, 0, sizeof path);
        path.t_f = NAN;
        CHECK(dsguard_exec6_request_start(exec, &path, &d) == DSGUARD_STATUS_NON_FINITE_INPUT);
        CHECK(d.index == 11);
        path.t_f = 0.0;
        CHECK(dsguard_exec6_request_start(exec, &path, NULL) == DSGUARD_STATUS_INVALID_ARGUMENT);
        memset(&in, 0, sizeof in);
        in.n_states = DSGUARD_TICK_STATES_MAX + 1;
        CHECK(dsguard_exec6_tick(exec, &in, &out) == DSGUARD_STATUS_INVALID_ARGUMENT);
        CHECK(dsguard_exec6_tick(exec, NULL, &out) == DSGUARD_STATUS_NULL_POINTER);
        CHECK(dsguard_exec6_tick(NULL, &in, &out) == DSGUARD_STATUS_NULL_POINTER);
        /* a state of another arm among valid ones: a status, the tick not
         * run, the output untouched */
        {
            Vehicle v = {{0.2, 0.5, -1.0, 0.3, 0.8, 0.1}, {0}, 0, 1000000000u};
            tick_input(&v, &in);
            v.seq++;
            sense(&v, &in.states[1]);
            in.states[1].n_joints = 7;
            in.n_states = 2;
            memset(&out, 0xab, sizeof out);
            CHECK(dsguard_exec6_tick(exec, &in, &out) == DSGUARD_STATUS_WRONG_JOINT_COUNT);
            CHECK(out.mode == 0xabababab && out.telemetry_valid == 0xabababab);
            /* both valid: the tick runs and reads the newer one */
            in.states[1].n_joints = 6;
            CHECK(dsguard_exec6_tick(exec, &in, &out) == DSGUARD_STATUS_OK);
            CHECK(out.telemetry_valid == 1 && out.telemetry.state_seq == 1 &&
                  out.telemetry.exec_ns == 0 && out.telemetry.rejected == 0);
        }
        cases += 8;
    }
    printf("invalid inputs: %d cases\n", cases);
}

int main(void)
{
    const DsguardModel6 *model;
    DsguardWorkspace6 *ws = NULL;
    uint32_t v = dsguard_abi_version();

    CHECK(v == DSGUARD_ABI_VERSION && v >> 16 == DSGUARD_ABI_VERSION_MAJOR);
    model = build_model();
    CHECK(dsguard_workspace6_size() <= sizeof ws_mem);
    CHECK(dsguard_workspace6_init(ws_mem, sizeof ws_mem, &ws) == DSGUARD_STATUS_OK);
    golden_configurations(model, ws);
    margin_sequence();
    tick_loop(model, ws);
    invalid_inputs(model, ws);
    if (failures != 0) {
        printf("capi c test: %d of %d checks failed\n", failures, checks);
        return 1;
    }
    printf("capi c test: all %d checks passed\n", checks);
    return 0;
}
