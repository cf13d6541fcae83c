"""Controller FMU, one per drifter: rendezvous laws (9)/(14) and the depth law (12)."""
from drifters_controller_core import fmu_base, physics  # bundled by `drifters build`


class Controller(fmu_base.Slave):
    author = "drifters project"
    description = "Distributed rendezvous controller of one drifter: laws (9)/(14) and depth law (12)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.parameter("model", physics.LAGRANGIAN, "0 = Lagrangian (3), law (9); 1 = drag (2), law (14)",
                       kind="integer")
        self.parameter("A", 0.3, "magnitude of the virtual law, < 1/(1 + epsilon)", "1")
        self.parameter("C", 0.2, "depth-law convergence rate", "1/s")
        self.parameter("M", 10.0, "bound on the depth-rate command after cancelling fz", "m/s")
        self.parameter("H", 100.0, "water depth", "m")
        self.parameter("alpha", 10.0, "wave ordering parameter", "m2/s")
        self.parameter("k", 0.12566370614359174, "wavenumber", "rad/m")
        self.parameter("omega", 0.12566370614359174, "wave frequency", "rad/s")
        self.parameter("phi", 0.0, "wave initial phase", "rad")
        self.parameter("cd_over_m", 0.0, "own drag parameter over mass (drag model)", "1/s")
        self.parameter("has_left", True, "a left neighbour exists (smaller initial x)", kind="boolean")
        self.parameter("has_right", True, "a right neighbour exists (larger initial x)", kind="boolean")
        for name, description, unit in (
                ("x", "own position", "m"), ("z", "own height (surface 0, bottom -H)", "m"),
                ("v", "own horizontal velocity", "m/s"), ("a", "own horizontal acceleration", "m/s2"),
                ("fz", "vertical water velocity at the drifter", "m/s"),
                ("x_left", "left neighbour's position", "m"),
                ("v_left", "left neighbour's velocity", "m/s"),
                ("a_left", "left neighbour's acceleration", "m/s2"),
                ("x_right", "right neighbour's position", "m"),
                ("v_right", "right neighbour's velocity", "m/s"),
                ("a_right", "right neighbour's acceleration", "m/s2")):
            self.input(name, -50.0 if name == "z" else 0.0, description, unit)
        self.output("u", "vertical speed command through the water: -fz + sat_M(law (12))", "m/s")
        self.output("w", "virtual control: the transformed depth d = cos(pi z/H) to track", "1")
        self.output("e", "tracking error d - w", "1")

    def refresh(self):
        self.u, self.w, self.e = physics.controller_outputs_scalar(
            self.model, self.A, self.C, self.M, self.H, self.alpha, self.k, self.omega, self.phi,
            self.cd_over_m, self._time, self.x, self.z, self.v, self.a, self.fz,
            self.x_left, self.v_left, self.a_left, self.x_right, self.v_right, self.a_right,
            float(self.has_left), float(self.has_right))
