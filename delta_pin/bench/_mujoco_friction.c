/* The Section 6 friction law as MuJoCo's passive-force callback (mjcb_passive).

   MuJoCo calls mjcb_passive at the end of mj_passive, at every evaluation of the forward
   dynamics (each step, each RK4 stage). The callback is process-wide, so it acts only on
   the models registered here, by address, and leaves every other model untouched.
   Per registered joint i with rate w at its dof:
     tau_F = g1 (tanh(g2 w) - tanh(g3 w)) + g4 tanh(g5 w) + g6 w,
   subtracted from qfrc_passive (friction opposes the motion). */
#include <math.h>
#include <mujoco/mjdata.h>
#include <mujoco/mjmodel.h>

#define DP_MAX_MODELS 64
#define DP_MAX_JOINTS 16

typedef struct {
  const mjModel* model;
  int n;
  int dof[DP_MAX_JOINTS];
  double g[6][DP_MAX_JOINTS];
} dp_entry;

static dp_entry dp_entries[DP_MAX_MODELS];
static int dp_count = 0;

static dp_entry* dp_find(const mjModel* m) {
  for (int k = 0; k < dp_count; ++k)
    if (dp_entries[k].model == m) return &dp_entries[k];
  return 0;
}

/* Register (or update) model m: n joints at dofs, gammas[k * n + i] = g_{k+1} of joint i.
   Returns 0, or -1 when n is out of range or the table is full. */
int dp_friction_register(const mjModel* m, int n, const int* dofs, const double* gammas) {
  if (n < 1 || n > DP_MAX_JOINTS) return -1;
  dp_entry* e = dp_find(m);
  if (!e) {
    if (dp_count == DP_MAX_MODELS) return -1;
    e = &dp_entries[dp_count++];
  }
  e->model = m;
  e->n = n;
  for (int i = 0; i < n; ++i) {
    e->dof[i] = dofs[i];
    for (int k = 0; k < 6; ++k) e->g[k][i] = gammas[k * n + i];
  }
  return 0;
}

/* Forget model m (its plant is gone; its address may be reused). */
void dp_friction_forget(const mjModel* m) {
  for (int k = 0; k < dp_count; ++k) {
    if (dp_entries[k].model == m) {
      dp_entries[k] = dp_entries[--dp_count];
      return;
    }
  }
}

int dp_friction_registered(void) { return dp_count; }

void dp_friction_passive(const mjModel* m, mjData* d) {
  const dp_entry* e = dp_find(m);
  if (!e) return;
  for (int i = 0; i < e->n; ++i) {
    const double w = d->qvel[e->dof[i]];
    const double tau = e->g[0][i] * (tanh(e->g[1][i] * w) - tanh(e->g[2][i] * w))
                       + e->g[3][i] * tanh(e->g[4][i] * w) + e->g[5][i] * w;
    d->qfrc_passive[e->dof[i]] -= tau;
  }
}
