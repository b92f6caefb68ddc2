/* Evaluates a table exported by `mpc-compile export-c TABLE -o DIR` at every point read
 * from stdin (nz state values, then ntheta scheduling values, whitespace separated) and
 * prints one line per point: status, region, then u on success (17 significant digits). */
#include <stdio.h>
#include "mpc_table.h"

int main(void) {
    double z[MPC_TABLE_NZ], theta[MPC_TABLE_NTHETA], u[MPC_TABLE_NU];
    for (;;) {
        for (int i = 0; i < MPC_TABLE_NZ; i++) if (scanf("%lf", &z[i]) != 1) return 0;
        for (int i = 0; i < MPC_TABLE_NTHETA; i++) if (scanf("%lf", &theta[i]) != 1) return 1;
        int region;
        int status = mpc_table_evaluate(z, theta, u, &region);
        printf("%d %d", status, region);
        for (int i = 0; status == MPC_TABLE_OK && i < MPC_TABLE_NU; i++) printf(" %.17g", u[i]);
        printf("\n");
    }
}
