/* lct_dobcpc.c: the state-struct wrapper around the generated step (lct_dobcpc_core.c). */
#include <string.h>
#include "lct_dobcpc.h"
#include "lct_dobcpc_core.h"

void lct_dobcpc_init(lct_dobcpc_state *s) {
  memset(s, 0, sizeof(*s));
}

double lct_dobcpc_step(lct_dobcpc_state *s, double theta_A, double omega_A, double theta_m,
                     double ref) {
  const casadi_real meas[3] = {theta_A, omega_A, theta_m};
  const casadi_real r = ref;
  casadi_real u = 0.0;
  casadi_real next[LCT_DOBCPC_N_STATE];
  const casadi_real *arg[3];
  casadi_real *res[2];
  casadi_int iw[1];
  casadi_real w[21];
  arg[0] = s->x;
  arg[1] = meas;
  arg[2] = &r;
  res[0] = &u;
  res[1] = next;
  lct_dobcpc_core(arg, res, iw, w, 0);
  memcpy(s->x, next, sizeof(next));
  return u;
}
