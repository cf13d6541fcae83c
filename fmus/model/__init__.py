"""The drifters' physics and mission logic as pure functions and small classes (numpy only).

``wave`` (the ocean flow), ``vehicle`` (drifter dynamics), ``control`` (laws (9), (12), (14),
depth keeping, gain conditions), ``estimation`` (Lemma 4.2, least squares, the online estimator),
``consensus`` (line-graph sums), ``sensors`` (what a drifter measures), ``autonomy`` (the phases of
one drifter's mission), ``signals`` (every signal's name, unit and description: the one table the
slaves declare from, the system wires by and the contract checks against).
"""
