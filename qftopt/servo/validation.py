"""The pneumatic servo as a :class:`~qftopt.validation.NonlinearModel` (``simulation: {model: pneumatic}``).

:data:`PNEUMATIC` is what :data:`qftopt.validation.MODELS` names for ``pneumatic``: the
section (:mod:`~qftopt.servo.section`), the closed-loop runs (:mod:`~qftopt.servo.simulation`)
and the stepped-sine measurements (:mod:`~qftopt.servo.measure`) of the paper's servo, behind
the interface the report and the CLI use.
"""

from __future__ import annotations

import os
import time
from typing import Mapping

from qftopt.errors import OutputError
from qftopt.servo import measure as me
from qftopt.servo import simulation as sm
from qftopt.servo.section import parse_simulation
from qftopt.validation import NonlinearModel

__all__ = ["PNEUMATIC", "PneumaticServo"]


class PneumaticServo(NonlinearModel):
    """The nonlinear pneumatic servo of the paper (eq. (1)–(2)); see ``docs/simulation.md``
    and ``docs/measurement.md``."""

    name = "pneumatic"
    title = "the pneumatic servo"
    measures = True

    def parse(self, spec):
        """:func:`~qftopt.servo.section.parse_simulation`."""
        return parse_simulation(spec)

    def simulate(self, spec, designs: Mapping, *, scenario: str | None = None, fitted_prefilters: Mapping | None = None,
                 settings=None, workers: int | None = None, quiet: bool = False) -> dict:
        """:func:`~qftopt.servo.simulation.simulate_designs`; the fitted prefilters are used
        when the section says ``prefilter: fitted``."""
        sim = parse_simulation(spec)
        prefilters = dict(fitted_prefilters or {}) if sim is not None and sim.prefilter == "fitted" else None
        return sm.simulate_designs(spec, dict(designs), scenario, prefilters, settings, quiet, workers)

    def summary_lines(self, results: Mapping) -> list:
        """:func:`~qftopt.servo.simulation.summary_lines`."""
        return sm.summary_lines(results)

    def to_dict(self, spec, results: Mapping) -> dict:
        """:func:`~qftopt.servo.simulation.to_dict`."""
        return sm.to_dict(spec, results)

    def result_png(self, result: Mapping) -> bytes:
        """:func:`~qftopt.servo.simulation.simulation_png`."""
        return sm.simulation_png(result)

    def html_section(self, spec, results: Mapping, images: Mapping | None = None) -> str:
        """:func:`~qftopt.servo.simulation.html_section`."""
        return sm.html_section(spec, results, images)

    def write_plots(self, spec, results: Mapping, out_dir: str) -> list:
        """:func:`~qftopt.servo.simulation.make_plots`."""
        return sm.make_plots(spec, results, out_dir)

    def measure_files(self, spec, out_dir: str, options: Mapping, *, command: str = "", force: bool = False,
                      quiet: bool = False, workers: int | None = None) -> list:
        """Stepped-sine measurements (:func:`~qftopt.servo.measure.measure_points`) written as
        ``Px.csv``, ``Pp.csv``, ``Pdx.csv`` and ``Pdp.csv`` in ``out_dir``.

        Parameters
        ----------
        spec : Spec
        out_dir : str
        options : mapping
            ``points_per_decade`` (12), ``omega_min``, ``omega_max`` (rad/s; default the
            spec's range), ``noise_x`` (m) and ``noise_p`` (Pa) (sensor noise sd,
            :data:`~qftopt.servo.measure.DEFAULT_NOISE`), ``seed`` (0), ``kp`` (V/m, the
            holding loop's gain, 5), ``positions`` (m), ``masses`` (kg), ``loads`` (N) (the
            members, :func:`~qftopt.servo.measure.default_members`).
        command, force, quiet, workers
            As :meth:`qftopt.validation.NonlinearModel.measure_files`.

        Returns
        -------
        list of str
            The run in one line, ``wrote PATH`` per file, the agreement with the spec's
            linear model (centred members) and the largest distortion and spool opening.

        Raises
        ------
        OutputError
            If a file exists and ``force`` is not given (before any work).
        SpecError
            For a setting out of range (key path the option: ``--omega-min``, ...).
        """
        import numpy as np

        from qftopt.common.output import check_output_path

        paths = {c: os.path.join(out_dir, f"{c}.csv") for c in me.CHANNELS}
        for path in paths.values():
            check_output_path(path, protect=[spec.file])
            if os.path.exists(path) and not force:
                raise OutputError(f"{path}: exists; give --force to overwrite")
        omega = me.default_omega(spec, options.get("points_per_decade", 12), options.get("omega_min"),
                                 options.get("omega_max"))
        kwargs = {k: options[k] for k in ("positions", "masses", "loads") if options.get(k) is not None}
        members = me.default_members(spec, **kwargs)
        noise = {"x": options.get("noise_x", me.DEFAULT_NOISE["x"]), "P_L": options.get("noise_p", me.DEFAULT_NOISE["P_L"])}
        seed = options.get("seed", 0)
        experiment = me.Experiment(Kp=options.get("kp", me.Experiment.Kp))
        t0 = time.perf_counter()
        points = me.measure_points(spec, members, omega, noise=noise, seed=seed, experiment=experiment,
                                   workers=workers, quiet=quiet)
        seconds = time.perf_counter() - t0
        data = me.rows(points)
        lines = [f"{len(members)} members x {len(omega)} frequencies ({omega[0]:g} to {omega[-1]:g} rad/s), "
                 f"{2 * len(points)} records in {seconds:.1f} s"]
        for c in me.CHANNELS:
            header = me.csv_header(c, command or None, noise, seed, experiment)
            lines.append(f"wrote {me.write_csv(paths[c], data[c], header, protect=[spec.file])}")
        labels = me.member_labels(spec, members)
        centred = [i for i, m in enumerate(members) if m.load == 0]
        if centred:
            ref = me.linear_channels(spec, [members[i] for i in centred], omega)
            err = me.relative_errors(points, ref, [labels[i] for i in centred], omega)
            parts = [f"{c} median {100 * np.nanmedian(err[c]):.2g} %, max {100 * np.nanmax(err[c]):.2g} %"
                     for c in me.CHANNELS]
            lines.append("  |measured/linear - 1| against the spec's linear model: " + "; ".join(parts))
        lines.append(f"  largest harmonic distortion {100 * max(p.distortion for p in points):.2g} %, "
                     f"largest spool opening {1e3 * max(p.spool_peak for p in points):.3g} mm")
        return lines


PNEUMATIC = PneumaticServo()
"""The servo's :class:`~qftopt.validation.NonlinearModel`."""
