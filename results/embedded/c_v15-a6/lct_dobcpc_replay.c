/* lct_dobcpc_replay.c: replays a CSV of controller inputs through lct_dobcpc_step.
 * Input lines: theta_A,omega_A,theta_m,ref (rad, rad/s, rad, rad); a header line is
 * skipped. Output: one u_c [V] per line, printed with 17 significant digits. */
#include <stdio.h>
#include "lct_dobcpc.h"

int main(int argc, char **argv) {
  FILE *in = stdin;
  char line[512];
  lct_dobcpc_state s;
  double a, w, m, r;
  if (argc > 1) {
    in = fopen(argv[1], "r");
    if (!in) {
      fprintf(stderr, "cannot open %s\n", argv[1]);
      return 1;
    }
  }
  lct_dobcpc_init(&s);
  while (fgets(line, sizeof line, in)) {
    if (sscanf(line, "%lf,%lf,%lf,%lf", &a, &w, &m, &r) != 4) continue;
    printf("%.17g\n", lct_dobcpc_step(&s, a, w, m, r));
  }
  if (in != stdin) fclose(in);
  return 0;
}
