/*
 * fmi2_rig.c -- the project's C test master for a system of FMI 2.0 co-simulation FMUs
 * (a rig SSP, flattened into a plan by tests/chost.py: rig_plan), fixed-step Jacobi
 * coupling as rigsim's FMPy master does it.  Nothing here knows about Python: it proves
 * that several different FMUs of the project (drillstring.fmu and its controllers) run
 * side by side in a non-Python process through their native FMI layers.
 *
 * Usage: fmi2_rig PLAN_FILE CSV_FILE
 *
 * PLAN_FILE, one directive per line (whitespace separated; values in C syntax):
 *   fmu NAME DIR GUID MODEL_IDENTIFIER      an extracted FMU instance, in coupling order
 *   set NAME r|i|b VR VALUE                 a parameter value, applied in file order after
 *                                           fmi2Instantiate + fmi2SetupExperiment
 *   connect SRC VR DST VR FACTOR OFFSET     a Real connection: dst = factor * src + offset
 *   record NAME VR                          a Real variable written to CSV_FILE
 *   run T0 H N                              N steps of H from T0
 *
 * Sequence (rigsim.master.Master): instantiate (loggingOn) and fmi2SetupExperiment(T0,
 * stop T0 + N H) each; the parameter values; fmi2EnterInitializationMode each; as many
 * passes as there are FMUs of (connected inputs whose source is finite, then outputs);
 * fmi2ExitInitializationMode each; then per step: every input from the outputs at the
 * start of the step, fmi2DoStep each, outputs read.  CSV: "time,NAME.vrVR,..." with %.17g,
 * one row after initialization and one per step.  Exit 0 when every call returned
 * fmi2OK or fmi2Warning, 1 otherwise (the call is printed), 2 usage, 3 load/instantiate.
 *
 * Compile: cc -std=c11 -O2 -Wall -Wextra -I<fmpy>/c-code -o fmi2_rig fmi2_rig.c -ldl
 */
#define _XOPEN_SOURCE 700
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"

#define MAX_FMUS 16
#define MAX_ITEMS 512

typedef struct {
    char name[1024], dir[1024], guid[1024], id[1024];
    void *lib;
    fmi2Component c;
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2DoStepTYPE *step;
    fmi2GetRealTYPE *get_real;
    fmi2SetRealTYPE *set_real;
    fmi2SetIntegerTYPE *set_integer;
    fmi2SetBooleanTYPE *set_boolean;
    fmi2TerminateTYPE *terminate;
    fmi2FreeInstanceTYPE *free_instance;
} Fmu;

typedef struct { int fmu; char type; unsigned vr; double value; } Setting;
typedef struct { int src; unsigned src_vr; int dst; unsigned dst_vr; double factor, offset, value; } Connection;
typedef struct { int fmu; unsigned vr; } Record;

static Fmu fmus[MAX_FMUS];
static int n_fmus;
static Setting settings[MAX_ITEMS];
static int n_settings;
static Connection links[MAX_ITEMS];
static int n_links;
static Record records[MAX_ITEMS];
static int n_records;
static int failed;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env;
    char text[4096];
    va_list ap;
    va_start(ap, message);
    vsnprintf(text, sizeof text, message, ap);
    va_end(ap);
    printf("[%d] %s %s: %s\n", (int)status, name ? name : "", category ? category : "", text);
}

static int check(fmi2Status s, const char *what, const Fmu *f) {
    if (s > fmi2Warning) {
        printf("status %s %s: %d\n", what, f->name, (int)s);
        failed = 1;
        return 0;
    }
    return 1;
}

static int find(const char *name) {
    for (int k = 0; k < n_fmus; k++)
        if (strcmp(fmus[k].name, name) == 0) return k;
    fprintf(stderr, "unknown FMU %s\n", name);
    exit(2);
}

#define SYM(f, field, T, sym)                                                                    \
    do {                                                                                         \
        f->field = (T *)dlsym(f->lib, sym);                                                      \
        if (!f->field) { printf("missing %s in %s\n", sym, f->name); exit(3); }                  \
    } while (0)

static void load(Fmu *f) {
    char path[2048];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", f->dir, f->id);
    f->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!f->lib) { printf("dlopen failed: %s\n", dlerror()); exit(3); }
    SYM(f, instantiate, fmi2InstantiateTYPE, "fmi2Instantiate");
    SYM(f, setup, fmi2SetupExperimentTYPE, "fmi2SetupExperiment");
    SYM(f, enter, fmi2EnterInitializationModeTYPE, "fmi2EnterInitializationMode");
    SYM(f, exit_init, fmi2ExitInitializationModeTYPE, "fmi2ExitInitializationMode");
    SYM(f, step, fmi2DoStepTYPE, "fmi2DoStep");
    SYM(f, get_real, fmi2GetRealTYPE, "fmi2GetReal");
    SYM(f, set_real, fmi2SetRealTYPE, "fmi2SetReal");
    SYM(f, set_integer, fmi2SetIntegerTYPE, "fmi2SetInteger");
    SYM(f, set_boolean, fmi2SetBooleanTYPE, "fmi2SetBoolean");
    SYM(f, terminate, fmi2TerminateTYPE, "fmi2Terminate");
    SYM(f, free_instance, fmi2FreeInstanceTYPE, "fmi2FreeInstance");
}

/* every connection's source value (outputs at the start of the step) */
static void read_sources(void) {
    for (int k = 0; k < n_links; k++) {
        Connection *l = &links[k];
        double y = NAN;
        check(fmus[l->src].get_real(fmus[l->src].c, &l->src_vr, 1, &y), "fmi2GetReal", &fmus[l->src]);
        l->value = l->factor * y + l->offset;
    }
}

static void write_inputs(int finite_only) {
    for (int k = 0; k < n_links; k++) {
        Connection *l = &links[k];
        if (finite_only && !isfinite(l->value)) continue;
        check(fmus[l->dst].set_real(fmus[l->dst].c, &l->dst_vr, 1, &l->value), "fmi2SetReal", &fmus[l->dst]);
    }
}

static void record_row(FILE *out, double t) {
    fprintf(out, "%.17g", t);
    for (int k = 0; k < n_records; k++) {
        double y = NAN;
        check(fmus[records[k].fmu].get_real(fmus[records[k].fmu].c, &records[k].vr, 1, &y), "fmi2GetReal",
              &fmus[records[k].fmu]);
        fprintf(out, ",%.17g", y);
    }
    fprintf(out, "\n");
}

int main(int argc, char **argv) {
    if (argc != 3) { fprintf(stderr, "usage: fmi2_rig PLAN_FILE CSV_FILE\n"); return 2; }
    setvbuf(stdout, NULL, _IOLBF, 0);
    FILE *plan = fopen(argv[1], "r");
    if (!plan) { fprintf(stderr, "cannot read %s\n", argv[1]); return 2; }
    double t0 = 0.0, h = 0.0;
    long n_steps = 0;
    char line[4096], a[1024], b[1024], c[1024], d[1024];
    while (fgets(line, sizeof line, plan)) {
        if (sscanf(line, "fmu %127s %1023s %127s %127s", a, b, c, d) == 4 && n_fmus < MAX_FMUS) {
            Fmu *f = &fmus[n_fmus++];
            snprintf(f->name, sizeof f->name, "%s", a);
            snprintf(f->dir, sizeof f->dir, "%s", b);
            snprintf(f->guid, sizeof f->guid, "%s", c);
            snprintf(f->id, sizeof f->id, "%s", d);
        } else if (strncmp(line, "set ", 4) == 0 && n_settings < MAX_ITEMS) {
            Setting *s = &settings[n_settings++];
            char type;
            if (sscanf(line, "set %1023s %c %u %lf", a, &type, &s->vr, &s->value) != 4) return 2;
            s->fmu = find(a);
            s->type = type;
        } else if (strncmp(line, "connect ", 8) == 0 && n_links < MAX_ITEMS) {
            Connection *l = &links[n_links++];
            if (sscanf(line, "connect %1023s %u %1023s %u %lf %lf", a, &l->src_vr, b, &l->dst_vr, &l->factor,
                       &l->offset) != 6) return 2;
            l->src = find(a);
            l->dst = find(b);
            l->value = l->offset; /* the master's connectors start at 0.0: factor * 0 + offset */
        } else if (strncmp(line, "record ", 7) == 0 && n_records < MAX_ITEMS) {
            Record *r = &records[n_records++];
            if (sscanf(line, "record %1023s %u", a, &r->vr) != 2) return 2;
            r->fmu = find(a);
        } else if (sscanf(line, "run %lf %lf %ld", &t0, &h, &n_steps) == 3) {
            /* the run */
        }
    }
    fclose(plan);
    if (n_fmus == 0 || h <= 0.0 || n_steps < 1) { fprintf(stderr, "plan without fmu or run\n"); return 2; }
    FILE *out = fopen(argv[2], "w");
    if (!out) return 2;
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    for (int k = 0; k < n_fmus; k++) {
        Fmu *f = &fmus[k];
        load(f);
        char uri[1100];
        snprintf(uri, sizeof uri, "file://%s/resources", f->dir);
        f->c = f->instantiate(f->name, fmi2CoSimulation, f->guid, uri, &cb, fmi2False, fmi2True);
        if (!f->c) { printf("fmi2Instantiate %s returned NULL\n", f->name); return 3; }
        check(f->setup(f->c, fmi2False, 0.0, t0, fmi2True, t0 + n_steps * h), "fmi2SetupExperiment", f);
    }
    for (int k = 0; k < n_settings; k++) {
        Setting *s = &settings[k];
        Fmu *f = &fmus[s->fmu];
        if (s->type == 'r') check(f->set_real(f->c, &s->vr, 1, &s->value), "fmi2SetReal", f);
        else {
            fmi2Integer v = (fmi2Integer)s->value;
            if (s->type == 'i') check(f->set_integer(f->c, &s->vr, 1, &v), "fmi2SetInteger", f);
            else check(f->set_boolean(f->c, &s->vr, 1, &v), "fmi2SetBoolean", f);
        }
    }
    for (int k = 0; k < n_fmus; k++) check(fmus[k].enter(fmus[k].c), "fmi2EnterInitializationMode", &fmus[k]);
    for (int pass = 0; pass < n_fmus; pass++) {
        write_inputs(1);
        read_sources();
    }
    for (int k = 0; k < n_fmus; k++) check(fmus[k].exit_init(fmus[k].c), "fmi2ExitInitializationMode", &fmus[k]);
    read_sources();
    write_inputs(0);
    fprintf(out, "time");
    for (int k = 0; k < n_records; k++) fprintf(out, ",%s.vr%u", fmus[records[k].fmu].name, records[k].vr);
    fprintf(out, "\n");
    record_row(out, t0);
    for (long i = 0; i < n_steps && !failed; i++) {
        double t = t0 + i * h, t_next = t0 + (i + 1) * h;
        write_inputs(0);  /* Jacobi: every input from the outputs at the start of the step */
        for (int k = 0; k < n_fmus; k++) check(fmus[k].step(fmus[k].c, t, t_next - t, fmi2True), "fmi2DoStep", &fmus[k]);
        read_sources();
        record_row(out, t_next);
    }
    fclose(out);
    for (int k = 0; k < n_fmus; k++) {
        fmus[k].terminate(fmus[k].c);
        fmus[k].free_instance(fmus[k].c);
    }
    for (int k = 0; k < n_fmus; k++) dlclose(fmus[k].lib);
    printf("rig: exit %d\n", failed);
    return failed;
}
