/* docs/tutorial.md, step 5: the exported controller in C. Compile with
 *   cc -std=c99 -O2 -ffp-contract=off -I/tmp/di_c docs/tutorial/main.c /tmp/di_c/di.c -o /tmp/di_main
 */
#include <stdio.h>
#include "di.h"

int main(void) {
    const double z[2] = {-4.0, 1.0};    /* position, velocity */
    const double theta[2] = {0.5, 0.5}; /* gain g = 0.75 */
    double u[1];
    int region;
    int status = di_evaluate(z, theta, u, &region);
    if (status != 0) {
        printf("status %d (1: outside every region)\n", status);
        return 1;
    }
    printf("region %d  u = %.17g\n", region, u[0]);
    return 0;
}
