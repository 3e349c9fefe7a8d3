"""Validation of designs on a nonlinear model: the hook the report and the CLI reach a model by.

A spec's ``simulation:`` section names the nonlinear model its designs are run on
(``model:``, default :data:`DEFAULT_MODEL`). :data:`MODELS` maps each model name to a
:class:`NonlinearModel`, or to the ``"module:attribute"`` where one lives, imported when it is
first asked for (fsspec's ``known_implementations`` names its filesystems by import path the
same way). The report (:mod:`qftopt.report`) and the CLI ask :func:`spec_validation`,
:func:`model_named` and :func:`measuring_model`; they name no model. The one model shipped is
the paper's pneumatic servo (:mod:`qftopt.servo`, ``model: pneumatic``).

A new model is a :class:`NonlinearModel` and one entry in :data:`MODELS`.
"""

from __future__ import annotations

import abc
import difflib
import importlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from qftopt.errors import SpecError, typename

__all__ = ["DEFAULT_MODEL", "MODELS", "NonlinearModel", "Validation", "measuring_model", "model_named",
           "spec_validation"]

DEFAULT_MODEL = "pneumatic"
"""The model of a ``simulation:`` section without a ``model:`` key."""

MODELS: dict = {"pneumatic": "qftopt.servo.validation:PNEUMATIC"}
"""Model name → :class:`NonlinearModel`, or the ``"module:attribute"`` path of one."""


class NonlinearModel(abc.ABC):
    """What a nonlinear model offers the report and the CLI.

    A model reads its own ``simulation:`` section (:meth:`parse`) and computes one result per
    design (:meth:`simulate`): plain, picklable data (the report computes it in forked worker
    processes), which only the model's own views read (:meth:`summary_lines`, :meth:`to_dict`,
    :meth:`result_png`, :meth:`html_section`, :meth:`write_plots`).

    Attributes
    ----------
    name : str
        The ``simulation.model`` value that selects the model.
    title : str
        What it is, in words, for messages (``"the pneumatic servo"``).
    measures : bool
        Whether it offers simulated frequency-response measurements (:meth:`measure_files`,
        ``qftopt measure``).
    """

    name: str = ""
    title: str = ""
    measures: bool = False

    @abc.abstractmethod
    def parse(self, spec) -> Any:
        """The spec's ``simulation:`` section, validated.

        Parameters
        ----------
        spec : Spec

        Returns
        -------
        object
            With at least ``report`` (bool: whether the HTML report shows the section) and
            ``scenarios`` (mapping of scenario name → scenario).

        Raises
        ------
        SpecError
            With the key path ``simulation.…`` and the spec's file.
        """

    @abc.abstractmethod
    def simulate(self, spec, designs: Mapping, *, scenario: str | None = None, fitted_prefilters: Mapping | None = None,
                 settings=None, workers: int | None = None, quiet: bool = False) -> dict:
        """Run designs on the model.

        Parameters
        ----------
        spec : Spec
        designs : mapping
            Design name → tunable values.
        scenario : str, optional
            Only this scenario of the section.
        fitted_prefilters : mapping, optional
            Design name → the prefilter the report fitted for it, for a section that asks for
            a fitted prefilter (nothing is then fitted again).
        settings : ViewSettings, optional
        workers : int, optional
            Worker processes (:func:`qftopt.common.workers.fork_map`); 1: in this process.
        quiet : bool
            No progress bar.

        Returns
        -------
        dict
            Design name → result.
        """

    @abc.abstractmethod
    def summary_lines(self, results: Mapping) -> list:
        """Human-readable lines about results of :meth:`simulate` (units beside the values)."""

    @abc.abstractmethod
    def to_dict(self, spec, results: Mapping) -> dict:
        """Results of :meth:`simulate` as plain data for JSON."""

    @abc.abstractmethod
    def result_png(self, result: Mapping) -> bytes:
        """One design's result drawn as the PNG the report embeds."""

    @abc.abstractmethod
    def html_section(self, spec, results: Mapping, images: Mapping | None = None) -> str:
        """The report's section for results of :meth:`simulate` (``images``: :meth:`result_png` by design)."""

    @abc.abstractmethod
    def write_plots(self, spec, results: Mapping, out_dir: str) -> list:
        """Write one figure per design into ``out_dir``; the files written."""

    def measure_files(self, spec, out_dir: str, options: Mapping, *, command: str = "", force: bool = False,
                      quiet: bool = False, workers: int | None = None) -> list:
        """Simulated frequency-response measurements written as FRD files (models with ``measures``).

        Parameters
        ----------
        spec : Spec
        out_dir : str
            The folder of the files.
        options : mapping
            The experiment's settings (``qftopt measure``'s options, by name).
        command : str
            The command that reproduces the run, for the files' headers.
        force : bool
            Overwrite existing files.
        quiet : bool
            No progress bar.
        workers : int, optional
            Worker processes.

        Returns
        -------
        list of str
            Lines about the measurement and the files written.
        """
        raise NotImplementedError(f"{self.title} offers no simulated measurement")


@dataclass(frozen=True)
class Validation:
    """A spec's ``simulation:`` section: the model it names and the section as that model read it.

    Attributes
    ----------
    model : NonlinearModel
    section : object
        :meth:`NonlinearModel.parse` of the spec.
    """

    model: NonlinearModel
    section: Any

    @property
    def in_report(self) -> bool:
        """Whether the HTML report shows the section (its ``report`` key)."""
        return bool(self.section.report)


def model_named(name: Any, path: str = "simulation.model", file: str = "") -> NonlinearModel:
    """The model registered as ``name`` in :data:`MODELS`.

    Parameters
    ----------
    name : str
    path, file : str
        Where the name was given, for the error.

    Returns
    -------
    NonlinearModel

    Raises
    ------
    SpecError
        If ``name`` is not a registered model's name.
    """
    if not isinstance(name, str):
        raise SpecError(f"expected a model name (a string), got {typename(name)}", path, file=file)
    if name not in MODELS:
        close = difflib.get_close_matches(name, list(MODELS), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise SpecError(f"unknown model {name!r}{hint}; models: {', '.join(MODELS)}", path, file=file)
    entry = MODELS[name]
    if isinstance(entry, str):
        module, _, attribute = entry.partition(":")
        entry = getattr(importlib.import_module(module), attribute)
    return entry


def _section_model_name(spec) -> str | None:
    data = spec.raw.get("simulation") if isinstance(spec.raw, Mapping) else None
    if data is None:
        return None
    if not isinstance(data, Mapping):
        raise SpecError(f"expected a mapping, got {typename(data)}", "simulation", file=spec.file)
    return data.get("model", DEFAULT_MODEL)


def spec_validation(spec) -> Validation | None:
    """The model a spec's ``simulation:`` section names, and the section as it reads it.

    Parameters
    ----------
    spec : Spec

    Returns
    -------
    Validation or None
        ``None`` when the spec has no ``simulation:`` section.

    Raises
    ------
    SpecError
        If the section names no registered model, or the model finds it invalid.
    """
    name = _section_model_name(spec)
    if name is None:
        return None
    model = model_named(name, file=spec.file)
    return Validation(model, model.parse(spec))


def _measurable() -> str:
    names = [n for n in MODELS if model_named(n).measures]
    if len(names) == 1:
        return f"only {model_named(names[0]).title} ({names[0]!r}) can be measured"
    return f"models that can be measured: {', '.join(names) or 'none'}"


def measuring_model(spec, name: str | None = None, path: str = "--model", file: str = "<command line>") -> NonlinearModel:
    """The model whose frequency responses ``qftopt measure`` simulates.

    Parameters
    ----------
    spec : Spec
    name : str, optional
        The model asked for; default the one the spec's ``simulation:`` section names
        (:data:`DEFAULT_MODEL` without a section).
    path, file : str
        Where ``name`` was given, for the error.

    Returns
    -------
    NonlinearModel
        With ``measures`` set.

    Raises
    ------
    SpecError
        If the model is unknown or offers no measurement; the message says which can be measured.
    """
    if name is None:
        name = _section_model_name(spec)
        path, file = ("simulation.model", spec.file) if name is not None else (path, file)
        name = DEFAULT_MODEL if name is None else name
    if not isinstance(name, str) or name not in MODELS:
        close = difflib.get_close_matches(name, list(MODELS), n=1) if isinstance(name, str) else []
        shown = (repr(name) if isinstance(name, str) else typename(name)) + (
            f" (did you mean {close[0]!r}?)" if close else "")
        raise SpecError(f"unknown model {shown}; {_measurable()}", path, file=file)
    model = model_named(name, path, file)
    if not model.measures:
        raise SpecError(f"model {name!r} offers no simulated measurement; {_measurable()}", path, file=file)
    return model
