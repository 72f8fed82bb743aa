/* replay: run an exported controller over a log of measured angles and references.
 *
 *   replay IN.csv OUT.csv
 *
 * IN.csv has the header
 *   t,theta_1,theta_2,theta_3,theta_ref_1,theta_ref_2,theta_ref_3,
 *   theta_dot_ref_1,theta_dot_ref_2,theta_dot_ref_3,theta_ddot_ref_1,theta_ddot_ref_2,theta_ddot_ref_3
 * (on one line; angles in rad, rates in rad/s, accelerations in rad/s^2, t in s) and one
 * sample a row; OUT.csv receives t,tau_1,tau_2,tau_3 [N m], one row per sample, each
 * number with 17 significant digits. Written by `delta-pin export`; the controller is
 * @LABEL@ (see @LABEL@.h).
 */
#include "@LABEL@.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define COLUMNS 13
static const char* const HEADER =
    "t,theta_1,theta_2,theta_3,theta_ref_1,theta_ref_2,theta_ref_3,theta_dot_ref_1,"
    "theta_dot_ref_2,theta_dot_ref_3,theta_ddot_ref_1,theta_ddot_ref_2,theta_ddot_ref_3";

static void strip(char* line) {
  size_t n = strlen(line);
  while (n > 0 && (line[n - 1] == '\n' || line[n - 1] == '\r')) line[--n] = '\0';
}

int main(int argc, char** argv) {
  char line[4096];
  FILE *in, *out;
  dp_controller controller;
  long row = 0;
  int status;
  if (argc != 3) {
    fprintf(stderr, "usage: %s IN.csv OUT.csv\n", argv[0]);
    return 2;
  }
  in = fopen(argv[1], "r");
  if (in == NULL) {
    fprintf(stderr, "replay: cannot read %s\n", argv[1]);
    return 2;
  }
  if (fgets(line, sizeof line, in) == NULL) {
    fprintf(stderr, "replay: %s is empty; expected the header %s\n", argv[1], HEADER);
    return 2;
  }
  strip(line);
  if (strcmp(line, HEADER) != 0) {
    fprintf(stderr, "replay: %s has the header\n  %s\nexpected\n  %s\n", argv[1], line, HEADER);
    return 2;
  }
  out = fopen(argv[2], "w");
  if (out == NULL) {
    fprintf(stderr, "replay: cannot write %s\n", argv[2]);
    return 2;
  }
  status = @LABEL@_init(&controller);
  if (status != 0) {
    fprintf(stderr, "replay: the controller's parameters are refused (status %d)\n", status);
    return 2;
  }
  fprintf(out, "t,tau_1,tau_2,tau_3\n");
  while (fgets(line, sizeof line, in) != NULL) {
    double v[COLUMNS], tau[3];
    char* cursor = line;
    int i;
    strip(line);
    if (line[0] == '\0') continue;
    ++row;
    for (i = 0; i < COLUMNS; ++i) {
      char* end;
      v[i] = strtod(cursor, &end);
      if (end == cursor || (i < COLUMNS - 1 && *end != ',') || (i == COLUMNS - 1 && *end != '\0')) {
        fprintf(stderr, "replay: %s data row %ld, column %d: expected %d numbers separated by "
                        "commas\n", argv[1], row, i + 1, COLUMNS);
        return 2;
      }
      cursor = end + 1;
    }
    if (@LABEL@_step(&controller, v[0], v + 1, v + 4, v + 7, v + 10, tau) != 0) {
      fprintf(stderr, "replay: data row %ld: the torque is not finite\n", row);
      return 1;
    }
    fprintf(out, "%.17g,%.17g,%.17g,%.17g\n", v[0], tau[0], tau[1], tau[2]);
  }
  fclose(in);
  if (fclose(out) != 0) {
    fprintf(stderr, "replay: writing %s failed\n", argv[2]);
    return 2;
  }
  return 0;
}
