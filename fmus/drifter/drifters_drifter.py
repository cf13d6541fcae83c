"""Vehicle plant FMU: one drifter, Lagrangian (3) or linear drag (2), depth held in [-H, 0]."""
from ..model import sampling, vehicle
from ..slave_base import Slave


class Drifter(Slave):
    author = "drifters project"
    description = "Underwater drifter: moves with (3) or is dragged by (2) the water; controls dz/dt = fz + u"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        codes = vehicle.MODELS.values()
        self.parameter("model", vehicle.LAGRANGIAN, "0 = Lagrangian (3), 1 = linear drag (2)",
                       kind="integer", minimum=min(codes), maximum=max(codes))
        self.parameter("cd_over_m", 0.0, "drag parameter over mass (drag model)", "1/s", 0.0)
        self.engine_parameters()
        self.vehicle_signals(" (drag model)")
        self.gradient_inputs()
        self.recover_input()
        self._vs = 0.0          # velocity state (drag model)
        self._uw = 0.0          # vertical speed through the water (the engine's state, tau > 0)
        self._fx_held = None    # the flow held over the last step (Lagrangian a)
        self._last_dt = 0.0
        self.start()

    def start(self):
        self.vehicle = vehicle.from_block("drifter", self.__dict__,
                                          vehicle.Engine(self.u_max, self.tau, self.pump_rate,
                                                         self.volume, self.pump_efficiency))
        self.x, self.z, self._vs = self.x0, min(max(self.z0, -self.H), 0.0), self.v0
        self._held = False
        self._uw = 0.0  # at rest in the water at t = 0
        self._us = 0.0  # the engine's set point (a pump model): neutral at t = 0
        self.energy = self.pumped = 0.0

    def _gradient(self):
        return (self.dfx_dx, self.dfx_dz, self.dfx_dt, self.dfz_dx, self.dfz_dz, self.dfz_dt)

    def _flow_here(self, window):
        """The flow inputs at this drifter's own (t, x, z): as given when their stamps say they
        were taken here and now (or say nothing), else brought here with the gradient."""
        fx, fz = self.fx, self.fz
        t_s = self.t_sample
        if t_s <= sampling.NO_STAMP or (t_s == self._time and self.x_sample == self.x
                                        and self.z_sample == self.z):
            return fx, fz  # no stamp, or taken here and now (our master): per step, no more
        speed = abs(fx) + abs(fz) + abs(self.u) + abs(self._vs)
        off = sampling.offset(self._time, self.x, self.z, self.t_sample, self.x_sample,
                              self.z_sample, window, speed)
        if off is None or off == (0.0, 0.0, 0.0):
            return fx, fz
        return sampling.brought_to(fx, fz, self._gradient(), *off)

    def advance(self, t, dt):
        if self._held or sampling.recovered(self.recover, self.z):
            self._held, self._vs, self._uw = True, 0.0, 0.0  # recovered: stays where it surfaced
            self._us = 0.0
            return
        fx, fz = self._flow_here(2.0 * dt)
        veh = self.vehicle
        engine = veh.engine
        pumped = engine.pumped  # the pump's rate limit and budget (vehicle.Engine.pump_step)
        if pumped:
            s_end, u_end, u_mean = engine.pump_step(self._us, self._uw, self.u, dt)
            vz = fz + (self._uw if self.tau > 0.0 else self._us)
        else:
            u_end, u_mean = engine.step(self._uw, self.u, dt)
            vz = fz + (self._uw if self.tau > 0.0 else u_mean)  # the speed at the step's start
        rx, rz = vehicle.path_rates(self._gradient(), veh.velocity(self._vs, fx), vz)
        z_from = self.z
        self.x, self.z, self._vs = veh.step(self.x, self.z, self._vs, fx, fz, u_mean, dt, self.H,
                                            rx, rz)
        self._uw = u_end
        if pumped:
            spent, volume = engine.spent(self._us, s_end, z_from, self.z)
            self._us = s_end
            self.energy += spent
            self.pumped += volume
        self._fx_held, self._last_dt = fx, dt

    def refresh(self):
        if self._held:
            self.v = self.a = 0.0
            return
        fx, _ = self._flow_here(2.0 * self._last_dt)
        veh = self.vehicle
        self.v = veh.velocity(self._vs, fx)
        # Lagrangian: the flow's change along the path over the last step (not used by the laws)
        self.a = veh.acceleration(self._vs, fx, self._fx_held, self._last_dt)
