/* FaultProbe: the WaveProbe FMU (wave_probe.c) plus injected faults, for testing a master.
 *
 * Extra variables: Integer parameter `fault` (0..7), Real parameter `fault_time` [s], and the
 * independent variable `time` [s] (readable with fmi2GetReal: the FMU's own clock).
 * A fault is due once the relevant time reaches fault_time (1e-9 relative tolerance):
 *   doStep faults (1, 2, 3, 6): the step whose currentCommunicationPoint >= fault_time;
 *   output faults (4, 5, 7):    any fmi2GetReal while the FMU time >= fault_time.
 *   0 none
 *   1 fmi2DoStep returns fmi2Discard; the step is not taken (fmi2LastSuccessfulTime = its start)
 *     and fmi2GetBooleanStatus(fmi2Terminated) turns true (the slave asks to end: every later
 *     step would be discarded too); the instance stays usable (getters, terminate, free)
 *   2 fmi2DoStep returns fmi2Error; the instance is latched in the error state
 *   3 fmi2DoStep returns fmi2Fatal; the instance is latched in the fatal state
 *   4 fmi2GetReal returns NaN for fx and fz, status fmi2OK
 *   5 fmi2GetReal returns +inf for fx and fz, status fmi2OK
 *   6 fmi2DoStep returns fmi2OK but the time no longer advances (from then on for every step:
 *     fmi2LastSuccessfulTime and `time` stay at the stall time, outputs are frozen in time)
 *   7 fmi2GetReal returns fmi2Error; the instance is latched in the error state
 * A latched instance answers every further call with the same status and never crashes.
 */
#define FAULT_PROBE 1
#include "wave_probe.c"
