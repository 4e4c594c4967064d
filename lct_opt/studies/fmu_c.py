"""The C text of the FMI 2.0 co-simulation wrapper around the generated controller step.

Owns the wrapper (``lct_fmi2.c``: instances, modes, value references, the whole-period
stepping and its refusals). Must not generate the controller step itself
(:mod:`lct_opt.studies.export_c`), declare the FMI types (:mod:`lct_opt.studies.fmi2_decl`)
or write files.
"""

from __future__ import annotations

from lct_opt.studies.export_c import PREFIX

WRAPPER_FILE = "lct_fmi2.c"

STEP_TOLERANCE = 1e-6
"""How far, in controller periods, a communication step may be from a whole number of
periods (and a communication point from the FMU's time) and still be accepted."""

WRAPPER = """\
/* lct_fmi2.c: FMI 2.0 co-simulation interface of the generated controller step ({prefix}.c).
 *
 * Value references: 0 theta_A [rad], 1 omega_A [rad/s], 2 theta_m [rad], 3 ref [rad]
 * (inputs); 4 u_c [V] (output). The controller ticks every LCT_PERIOD seconds from the start
 * time. At a tick, u_c is the command computed from the inputs set at that tick (direct
 * feedthrough from theta_A and ref): set the inputs, then read u_c. fmi2DoStep(t, h) runs
 * the ticks in [t, t + h) on the inputs last set, held; h must be a whole number of periods
 * and t the FMU's time, else it returns fmi2Error and logs why.
 */
#ifdef LCT_FMI2_OWN_DECLARATIONS
#include "lct_fmi2_decl.h"
#else
#include "fmi2Functions.h"
#endif
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "{prefix}.h"

#define LCT_GUID "{guid}"
#define LCT_PERIOD {period_hex} /* {period!r} s */
#define LCT_TOL {tol!r}
#define LCT_N_IN 4
#define LCT_VR_U_C 4

typedef enum {{
  LCT_INSTANTIATED, LCT_INITIALIZING, LCT_STEPPING, LCT_TERMINATED
}} lct_phase;

typedef struct {{
  fmi2CallbackLogger logger;
  fmi2CallbackFreeMemory free_memory;
  fmi2ComponentEnvironment env;
  char *name;
  int logging;
  lct_phase phase;
  double t_start;
  long long ticks;
  double in[LCT_N_IN];
  {prefix}_state state; /* at the current tick */
  {prefix}_state next;  /* after the current tick, once computed */
  double u;             /* command of the current tick, once computed */
  int computed;
}} lct_fmu;

static const double lct_start[LCT_N_IN] = {{0.0, 0.0, 0.0, 0.0}};

/* Messages carry no conversion characters, so a logger may treat them as format strings. */
static void lct_log(const lct_fmu *m, fmi2Status status, const char *msg) {{
  if (m->logger == NULL) return;
  if (status >= fmi2Warning) {{
    m->logger(m->env, m->name, status, status == fmi2Warning ? "logStatusWarning"
                                                             : "logStatusError", msg);
  }} else if (m->logging) {{
    m->logger(m->env, m->name, status, "logAll", msg);
  }}
}}

static fmi2Status lct_fail(const lct_fmu *m, const char *msg) {{
  lct_log(m, fmi2Error, msg);
  return fmi2Error;
}}

static void lct_clear(lct_fmu *m) {{
  memcpy(m->in, lct_start, sizeof(m->in));
  {prefix}_init(&m->state);
  m->ticks = 0;
  m->t_start = 0.0;
  m->computed = 0;
  m->u = 0.0;
  m->phase = LCT_INSTANTIATED;
}}

static double lct_now(const lct_fmu *m) {{
  return m->t_start + (double)m->ticks * LCT_PERIOD;
}}

static void lct_compute(lct_fmu *m) {{
  if (!m->computed) {{
    m->next = m->state;
    m->u = {prefix}_step(&m->next, m->in[0], m->in[1], m->in[2], m->in[3]);
    m->computed = 1;
  }}
}}

static void lct_tick(lct_fmu *m) {{
  lct_compute(m);
  m->state = m->next;
  m->computed = 0;
  m->ticks += 1;
}}

static fmi2Status lct_phase_in(const lct_fmu *m, unsigned allowed, const char *what) {{
  char msg[160];
  if (allowed & (1u << m->phase)) return fmi2OK;
  snprintf(msg, sizeof msg, "%s is not allowed in the current state of the FMU", what);
  return lct_fail(m, msg);
}}

#define LCT_ANY_BUT_TERMINATED \\
  ((1u << LCT_INSTANTIATED) | (1u << LCT_INITIALIZING) | (1u << LCT_STEPPING))
#define LCT_AFTER_INSTANTIATE \\
  ((1u << LCT_INITIALIZING) | (1u << LCT_STEPPING) | (1u << LCT_TERMINATED))

const char *fmi2GetTypesPlatform(void) {{ return fmi2TypesPlatform; }}

const char *fmi2GetVersion(void) {{ return fmi2Version; }}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {{
  lct_fmu *m = (lct_fmu *)c;
  (void)nCategories;
  (void)categories;
  if (m == NULL) return fmi2Error;
  m->logging = loggingOn ? 1 : 0;
  return fmi2OK;
}}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {{
  lct_fmu probe;
  lct_fmu *m;
  size_t len;
  (void)fmuResourceLocation;
  (void)visible;
  if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL)
    return NULL;
  memset(&probe, 0, sizeof probe);
  probe.logger = functions->logger;
  probe.env = functions->componentEnvironment;
  probe.name = (char *)(instanceName ? instanceName : "");
  if (fmuType != fmi2CoSimulation) {{
    lct_fail(&probe, "this FMU supports co-simulation only");
    return NULL;
  }}
  if (fmuGUID == NULL || strcmp(fmuGUID, LCT_GUID) != 0) {{
    lct_fail(&probe, "the GUID does not match this FMU's modelDescription.xml");
    return NULL;
  }}
  m = (lct_fmu *)functions->allocateMemory(1, sizeof(lct_fmu));
  if (m == NULL) return NULL;
  len = strlen(probe.name);
  m->name = (char *)functions->allocateMemory(len + 1, 1);
  if (m->name == NULL) {{
    functions->freeMemory(m);
    return NULL;
  }}
  memcpy(m->name, probe.name, len + 1);
  m->logger = functions->logger;
  m->free_memory = functions->freeMemory;
  m->env = functions->componentEnvironment;
  m->logging = loggingOn ? 1 : 0;
  lct_clear(m);
  return m;
}}

void fmi2FreeInstance(fmi2Component c) {{
  lct_fmu *m = (lct_fmu *)c;
  if (m == NULL) return;
  m->free_memory(m->name);
  m->free_memory(m);
}}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {{
  lct_fmu *m = (lct_fmu *)c;
  (void)toleranceDefined;
  (void)tolerance;
  (void)stopTimeDefined;
  (void)stopTime;
  if (m == NULL) return fmi2Error;
  if (lct_phase_in(m, 1u << LCT_INSTANTIATED, "fmi2SetupExperiment") != fmi2OK)
    return fmi2Error;
  if (!isfinite(startTime)) return lct_fail(m, "the start time must be a finite number");
  m->t_start = startTime;
  return fmi2OK;
}}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {{
  lct_fmu *m = (lct_fmu *)c;
  if (m == NULL) return fmi2Error;
  if (lct_phase_in(m, 1u << LCT_INSTANTIATED, "fmi2EnterInitializationMode") != fmi2OK)
    return fmi2Error;
  m->phase = LCT_INITIALIZING;
  return fmi2OK;
}}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {{
  lct_fmu *m = (lct_fmu *)c;
  if (m == NULL) return fmi2Error;
  if (lct_phase_in(m, 1u << LCT_INITIALIZING, "fmi2ExitInitializationMode") != fmi2OK)
    return fmi2Error;
  m->phase = LCT_STEPPING;
  return fmi2OK;
}}

fmi2Status fmi2Terminate(fmi2Component c) {{
  lct_fmu *m = (lct_fmu *)c;
  if (m == NULL) return fmi2Error;
  if (lct_phase_in(m, (1u << LCT_INITIALIZING) | (1u << LCT_STEPPING), "fmi2Terminate") !=
      fmi2OK)
    return fmi2Error;
  m->phase = LCT_TERMINATED;
  return fmi2OK;
}}

fmi2Status fmi2Reset(fmi2Component c) {{
  lct_fmu *m = (lct_fmu *)c;
  if (m == NULL) return fmi2Error;
  lct_clear(m);
  return fmi2OK;
}}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {{
  lct_fmu *m = (lct_fmu *)c;
  size_t i;
  if (m == NULL) return fmi2Error;
  if (nvr == 0) return fmi2OK;
  if (lct_phase_in(m, LCT_AFTER_INSTANTIATE, "fmi2GetReal") != fmi2OK) return fmi2Error;
  for (i = 0; i < nvr; i++) {{
    if (vr[i] < LCT_N_IN) {{
      value[i] = m->in[vr[i]];
    }} else if (vr[i] == LCT_VR_U_C) {{
      lct_compute(m);
      value[i] = m->u;
    }} else {{
      return lct_fail(m, "fmi2GetReal: unknown value reference (this FMU has 0 to 4)");
    }}
  }}
  return fmi2OK;
}}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {{
  lct_fmu *m = (lct_fmu *)c;
  size_t i;
  if (m == NULL) return fmi2Error;
  if (nvr == 0) return fmi2OK;
  if (lct_phase_in(m, LCT_ANY_BUT_TERMINATED, "fmi2SetReal") != fmi2OK) return fmi2Error;
  for (i = 0; i < nvr; i++) {{
    if (vr[i] == LCT_VR_U_C) return lct_fail(m, "fmi2SetReal: u_c is an output");
    if (vr[i] >= LCT_N_IN)
      return lct_fail(m, "fmi2SetReal: unknown value reference (the inputs are 0 to 3)");
  }}
  for (i = 0; i < nvr; i++) m->in[vr[i]] = value[i];
  m->computed = 0;
  return fmi2OK;
}}

static fmi2Status lct_no_variables(lct_fmu *m, size_t nvr, const char *what) {{
  char msg[160];
  if (m == NULL) return fmi2Error;
  if (nvr == 0) return fmi2OK;
  snprintf(msg, sizeof msg, "%s: this FMU has Real variables only", what);
  return lct_fail(m, msg);
}}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {{
  (void)vr;
  (void)value;
  return lct_no_variables((lct_fmu *)c, nvr, "fmi2GetInteger");
}}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {{
  (void)vr;
  (void)value;
  return lct_no_variables((lct_fmu *)c, nvr, "fmi2GetBoolean");
}}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {{
  (void)vr;
  (void)value;
  return lct_no_variables((lct_fmu *)c, nvr, "fmi2GetString");
}}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {{
  (void)vr;
  (void)value;
  return lct_no_variables((lct_fmu *)c, nvr, "fmi2SetInteger");
}}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {{
  (void)vr;
  (void)value;
  return lct_no_variables((lct_fmu *)c, nvr, "fmi2SetBoolean");
}}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {{
  (void)vr;
  (void)value;
  return lct_no_variables((lct_fmu *)c, nvr, "fmi2SetString");
}}

static fmi2Status lct_unsupported(fmi2Component c, const char *what) {{
  char msg[160];
  if (c == NULL) return fmi2Error;
  snprintf(msg, sizeof msg, "%s is not supported by this FMU (see modelDescription.xml)", what);
  return lct_fail((lct_fmu *)c, msg);
}}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {{
  (void)FMUstate;
  return lct_unsupported(c, "fmi2GetFMUstate");
}}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {{
  (void)FMUstate;
  return lct_unsupported(c, "fmi2SetFMUstate");
}}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {{
  (void)FMUstate;
  return lct_unsupported(c, "fmi2FreeFMUstate");
}}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {{
  (void)FMUstate;
  (void)size;
  return lct_unsupported(c, "fmi2SerializedFMUstateSize");
}}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size) {{
  (void)FMUstate;
  (void)serializedState;
  (void)size;
  return lct_unsupported(c, "fmi2SerializeFMUstate");
}}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {{
  (void)serializedState;
  (void)size;
  (void)FMUstate;
  return lct_unsupported(c, "fmi2DeSerializeFMUstate");
}}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c,
                                        const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {{
  (void)vUnknown_ref;
  (void)nUnknown;
  (void)vKnown_ref;
  (void)nKnown;
  (void)dvKnown;
  (void)dvUnknown;
  return lct_unsupported(c, "fmi2GetDirectionalDerivative");
}}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {{
  (void)vr;
  (void)nvr;
  (void)order;
  (void)value;
  return lct_unsupported(c, "fmi2SetRealInputDerivatives");
}}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {{
  (void)vr;
  (void)nvr;
  (void)order;
  (void)value;
  return lct_unsupported(c, "fmi2GetRealOutputDerivatives");
}}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {{
  lct_fmu *m = (lct_fmu *)c;
  char msg[320];
  double now, periods;
  long long k, n;
  (void)noSetFMUStatePriorToCurrentPoint;
  if (m == NULL) return fmi2Error;
  if (lct_phase_in(m, 1u << LCT_STEPPING, "fmi2DoStep") != fmi2OK) return fmi2Error;
  now = lct_now(m);
  if (!(fabs(currentCommunicationPoint - now) <= LCT_TOL * LCT_PERIOD + 1e-12 * fabs(now))) {{
    snprintf(msg, sizeof msg,
             "fmi2DoStep: the communication point %.17g s is not the FMU's time %.17g s "
             "(the controller neither goes back nor skips ticks)",
             currentCommunicationPoint, now);
    return lct_fail(m, msg);
  }}
  periods = communicationStepSize / LCT_PERIOD;
  n = (long long)floor(periods + 0.5);
  if (!(periods >= 0.5) || !(fabs(periods - (double)n) <= LCT_TOL)) {{
    snprintf(msg, sizeof msg,
             "fmi2DoStep: the communication step %.17g s is not a whole number of controller "
             "periods (%.17g s): use a positive multiple of the period",
             communicationStepSize, LCT_PERIOD);
    return lct_fail(m, msg);
  }}
  for (k = 0; k < n; k++) lct_tick(m);
  return fmi2OK;
}}

fmi2Status fmi2CancelStep(fmi2Component c) {{ return lct_unsupported(c, "fmi2CancelStep"); }}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {{
  (void)s;
  (void)value;
  return c == NULL ? fmi2Error : fmi2Discard;
}}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {{
  lct_fmu *m = (lct_fmu *)c;
  if (m == NULL) return fmi2Error;
  if (s != fmi2LastSuccessfulTime) return fmi2Discard;
  *value = lct_now(m);
  return fmi2OK;
}}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {{
  (void)s;
  (void)value;
  return c == NULL ? fmi2Error : fmi2Discard;
}}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s,
                                fmi2Boolean *value) {{
  if (c == NULL) return fmi2Error;
  if (s != fmi2Terminated) return fmi2Discard;
  *value = fmi2False;
  return fmi2OK;
}}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {{
  (void)s;
  (void)value;
  return c == NULL ? fmi2Error : fmi2Discard;
}}
"""


def wrapper_source(guid: str, period: float) -> str:
    """The wrapper's C text for an FMU with ``guid`` whose controller ticks every ``period``
    seconds (written as an exact hexadecimal literal).

    Raises
    ------
    ValueError
        When ``guid`` is not a braced hexadecimal GUID or ``period`` is not positive.
    """
    hexdigits = set("0123456789abcdef-")
    if not (guid.startswith("{") and guid.endswith("}") and set(guid[1:-1]) <= hexdigits):
        raise ValueError(f"not a GUID: {guid!r}")
    if not period > 0:
        raise ValueError(f"the controller period must be > 0 s, got {period}")
    return WRAPPER.format(
        prefix=PREFIX, guid=guid, period_hex=period.hex(), period=period, tol=STEP_TOLERANCE
    )
