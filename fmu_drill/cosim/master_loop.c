/* The fixed-step loop of fmu_drill.fmi.master.Master.run (no rollback) in C: the same FMI
 * calls, in the same order, with the same arguments as the Python loop, without a Python
 * bytecode or a ctypes call per FMI call (docs/fmi.md, "Where the time goes").
 *
 * For each step k in [k0, k1) (row j = j0 + k - k0 of the working buffer, t = t0 + k h), for
 * each FMU in the order: fmi2SetReal of each feed from the row (a feed's offset is relative to
 * row j: row j + 1 for the outputs of an FMU earlier in a Gauss-Seidel order), fmi2DoStep(t, h),
 * fmi2GetReal of the FMU's columns into row j + 1; then, after every FMU, fmi2GetBoolean of
 * each Boolean entry into the Boolean row j + 1. The first call that returns anything but
 * fmi2OK stops the loop: where[0..4] = step k, FMU (or Boolean entry) index, call (0 setReal,
 * 1 doStep, 2 getReal, 3 getBoolean), status, feed index (setReal), and the function returns 1;
 * the master handles that status and the rest of that step in Python. Returns 0 at k1.
 */
#include <stddef.h>

typedef int (*rw_fn)(void*, const unsigned int*, size_t, void*);
typedef int (*step_fn)(void*, double, double, int);

/* per FMU: component, setReal, doStep, getReal, first feed, feeds, read offset (bytes into
 * row j + 1), read count, read value references */
enum { U_COMP, U_SET, U_STEP, U_GET, U_FEED0, U_NFEED, U_ROFF, U_NREAD, U_RVR, U_SIZE };
/* per feed: byte offset from the start of row j, count, value references */
enum { F_OFF, F_N, F_VR, F_SIZE };
/* per Boolean entry: component, getBoolean, value references, count, byte offset into the
 * Boolean row j + 1 */
enum { B_COMP, B_GET, B_VR, B_N, B_OFF, B_SIZE };

__attribute__((visibility("default")))
int fmu_drill_cosim_steps(const long long* units, int nunits, const long long* feeds,
                          const long long* bools, int nbools, double t0, double h, long long k0,
                          long long k1, long long j0, char* rec, long long rowb, char* brec,
                          long long browb, long long* where)
{
    for (long long k = k0; k < k1; k++) {
        double t = t0 + (double)k * h;
        char* base = rec + (j0 + (k - k0)) * rowb;
        char* bbase = brec + (j0 + (k - k0) + 1) * browb;
        for (int i = 0; i < nunits; i++) {
            const long long* u = units + (size_t)i * U_SIZE;
            void* comp = (void*)u[U_COMP];
            int st;
            for (long long f = 0; f < u[U_NFEED]; f++) {
                const long long* fd = feeds + (size_t)(u[U_FEED0] + f) * F_SIZE;
                st = ((rw_fn)u[U_SET])(comp, (const unsigned int*)fd[F_VR], (size_t)fd[F_N],
                                       base + fd[F_OFF]);
                if (st) {
                    where[0] = k; where[1] = i; where[2] = 0; where[3] = st; where[4] = f;
                    return 1;
                }
            }
            st = ((step_fn)u[U_STEP])(comp, t, h, 1);
            if (st) {
                where[0] = k; where[1] = i; where[2] = 1; where[3] = st;
                return 1;
            }
            st = ((rw_fn)u[U_GET])(comp, (const unsigned int*)u[U_RVR], (size_t)u[U_NREAD],
                                   base + rowb + u[U_ROFF]);
            if (st) {
                where[0] = k; where[1] = i; where[2] = 2; where[3] = st;
                return 1;
            }
        }
        for (int i = 0; i < nbools; i++) {  /* the Booleans after every FMU stepped */
            const long long* b = bools + (size_t)i * B_SIZE;
            int st = ((rw_fn)b[B_GET])((void*)b[B_COMP], (const unsigned int*)b[B_VR],
                                       (size_t)b[B_N], bbase + b[B_OFF]);
            if (st) {
                where[0] = k; where[1] = i; where[2] = 3; where[3] = st;
                return 1;
            }
        }
    }
    return 0;
}
