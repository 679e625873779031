/* busrig.h - the closed loop over the real protocol stacks, in lock-step on the synthetic clock.
 *
 * The controller's own Modbus client (libmodbus, hal_modbus in lock-step) reads the simulated
 * sensors from a Modbus slave (mb_slave, serving what the plant's sensors read, in each
 * signal's register map) over loopback TCP or, for RTU, over a pseudo-terminal; its own CiA 408
 * master (hal_can) drives a simulated amplifier (can_valve_dev) over a socketpair that carries
 * CAN frames, and the amplifier's set-point drives the plant's spool. One thread steps it all in
 * a fixed order each tick, and the I/O is request and answer, so two runs exchange the same
 * frames at the same synthetic times and log the same bytes.
 *
 * One tick of the rig's clock (the controller's wait_until):
 *   1. the amplifier takes the frames the master sent on the last tick (the RPDO's set-point
 *      takes effect at its SYNC) and answers (TPDO1 with the spool, heartbeat, SDO answers);
 *   2. the plant steps one tick under the amplifier's spool. It is held in its initial
 *      equilibrium until the amplifier is ACTIVE and the master in RUN (as a line waits for
 *      its controller); the tick that finds them so is the plant's tick 0, with no step
 *      before it, and every signal's poll schedule starts on it, on the grid of the plant's
 *      ticks that `accumctl sim` models (hal_sim's poll_hz: a poll at tick 0, then every
 *      1/rate);
 *   3. the slave's registers take what the sensors read now;
 *   4. the polls due now go over the bus, stamped with the synthetic time.
 * Then the loop reads its HAL, steps and writes the set-point, which sends the RPDO and SYNC.
 * A device none of whose signals is on Modbus is read from the plant directly; a line speed not
 * on Modbus beside others that are is absent, as in accumctl run.
 *
 * A load cell or pressure transmitter on CAN (can.<signal>.node) is a CiA 404 device on the
 * valve's bus instead: the master's socketpair then ends in the rig, which is the bus. It hands
 * each frame the master sent to the amplifier (over a socketpair of its own, so the amplifier
 * is the same code) and to each sensor's device step, and the answers of all of them back to
 * the master, all within step 1. Each sensor's device answers the SYNC with what the plant's
 * sensor reads at the SYNC's time (before the plant's step), so its sample is stamped and
 * valued at the same instant. The plant's tick 0 waits for every CAN sensor's first sample too.
 * sim.can_fault stops a sensor's heartbeat or TPDO1 from sim.fault_at for sim.fault_for of the
 * plant's time.
 *
 * The lab's, not the daemon's: the I/O blocks (each poll waits for its answer), which is right
 * on a synthetic clock and wrong in a real-time loop. */
#ifndef BUSRIG_H
#define BUSRIG_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "can_valve_dev.h"
#include "hal.h"
#include "hal_can.h"
#include "hal_cansensor.h"
#include "hal_modbus.h"
#include "hal_sim.h"
#include "mb_slave.h"
#include "params.h"

enum busrig_transport { BUSRIG_NONE, BUSRIG_TCP, BUSRIG_RTU };

/* The sensors' registers of a simulated device: each enabled signal's value (and a good status
 * word and a counting heartbeat where its map has them) in the bank of one slave. */
struct sensor_bank {
    struct mb_slave *slave;
    struct regmap map[MBS_COUNT];
    bool on[MBS_COUNT];
    uint16_t heartbeat;
};

void sensor_bank_init(struct sensor_bank *b, struct mb_slave *slave,
                      const struct hal_modbus_cfg *cfg);
/* The registers take what the plant's sensors (bound in plant) read now. */
void sensor_bank_update(struct sensor_bank *b, struct hal *plant);

struct busrig {
    int transport;    /* enum busrig_transport */
    struct hal plant; /* the plant's own devices (hal_sim) */
    struct hal_sim *hs;
    double tick_s;
    uint64_t tick_ns, now_ns;
    bool running;      /* the plant steps (the amplifier has been ACTIVE) */
    uint64_t t_run_ns; /* when it started, on the loop's clock */
    unsigned long plant_ticks;
    struct hal_modbus_cfg mbcfg; /* the signals, pointed at the rig's slave */
    struct hal_modbus mb;
    struct mb_slave slave;
    struct sensor_bank bank;
    int pty_master, pty_slave; /* RTU */
    char pty_name[128];
    int can_fd[2];
    struct hal_can can;
    struct can_valve_dev dev;
    unsigned long poll_failures;
    /* The CANopen sensors (can.<signal>.node): their masters on the valve's bus, their
     * simulated devices (the cia404 device step) behind the rig's end of the socketpair. */
    int n_can_sensors;
    bool can_sensor_on[CAN_SENSOR_COUNT];
    struct hal_cansensor can_sensor[CAN_SENSOR_COUNT];
    struct c404_device can_sensor_dev[CAN_SENSOR_COUNT];
    int hub_bus_fd;      /* the rig's end of the master's socketpair, with CAN sensors */
    int hub_valve_fd[2]; /* [0] the rig's, [1] the amplifier's: its own socketpair then */
    struct co_frame hub_rx[64];
    int hub_n_rx;               /* the frames on the bus this tick, for the sensors */
    unsigned long hub_overflow; /* frames the sensors did not see (more than a tick holds) */
    int can_fault;              /* enum sim_can_fault */
    uint64_t can_fault_from, can_fault_to; /* in plant ticks */
    char err[256];                         /* why the clock failed */
};

/* Opens the rig for the plant hs (created without poll models: the bus polls here) and the
 * configuration's Modbus signals on the transport. 0, or -1 with a message. */
int busrig_open(struct busrig *r, const struct accum_config *cfg, int transport, struct hal_sim *hs,
                char *err, size_t errlen);
/* The controller's HAL: the rig's clock, the valve on the CAN master, the sensors on the Modbus
 * client (or the plant, for a device not on Modbus). */
void busrig_bind(struct busrig *r, struct hal *h);
/* What the rig did, one line. */
void busrig_describe(const struct busrig *r, char *buf, size_t len);
void busrig_close(struct busrig *r);

const char *busrig_transport_name(int transport);

#endif
