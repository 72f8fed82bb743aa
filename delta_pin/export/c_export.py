"""A study's controller as C for a robot's own loop: ``delta-pin export``.

The export is the compiled loop's own C (``kernel/c/dp_controllers.{h,c}``, copied), a
``<label>.h``/``<label>.c`` pair that holds the controller's parameters (the study's gains
and sample period, every number as a C99 hexadecimal literal, so that the C parameters
are the Python ones to the bit) in a ``const dp_params`` with ``_init``, ``_reset`` and
``_step`` functions, ``replay.c`` (a log of measured angles and references in, torques
out) and a Makefile whose default target builds ``replay``. The tests compile every
export with ``-std=c99 -Wall -Wextra -Werror -pedantic`` and hold its torques equal to the
Python controller's over a whole run with noise.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from ..controllers.base import Controller
from ..exceptions import ParameterError
from ..io.files import write_atomically
from ..kernel.native_controller import NATIVE_KINDS, NativeParameters

_SOURCES = Path(__file__).resolve().parents[1] / "kernel" / "c"
_TEMPLATES = Path(__file__).with_name("templates")
#: The units of dp_params' fields, for the comments of the exported parameters.
_UNITS = {"period": "s", "kp": "N m/rad", "kd": "N m s/rad", "n": "rad/s", "kt": "-",
          "e_max": "rad", "inertia": "kg m^2", "lambda1": "rad^(1/2)/s",
          "lambda2": "rad/s^2 (rad^(1/2)/s^2 as printed)", "x1_hat0": "rad",
          "x2_hat0": "rad/s", "bandwidth": "rad/s", "rho": "rad/s^2"}
_KIND_NAMES = {v: k for k, v in NATIVE_KINDS.items()}
_ENUMS = {"kind": {0: "DP_PD", 1: "DP_VIRTUAL_SENSOR", 2: "DP_STO_FILTERED", 3: "DP_LEVANT",
                   4: "DP_LINEAR_ESO", 5: "DP_TIME_DELAY"},
          "discretisation": {0: "DP_BACKWARD_EULER", 1: "DP_FORWARD_EULER", 2: "DP_TUSTIN"}}


@dataclass(frozen=True)
class Export:
    """What an export wrote: the files and the C name of the controller."""

    name: str
    files: tuple[Path, ...]


def c_name(label: str) -> str:
    """``label`` as a C identifier (letters, digits and underscores; no leading digit)."""
    name = re.sub(r"\W", "_", label, flags=re.ASCII)
    return f"c_{name}" if not name or name[0].isdigit() else name


def _number(value: float) -> str:
    """A double as a C99 hexadecimal literal (exact), or the integer it is."""
    if isinstance(value, bool | int):
        return str(int(value))
    return float(value).hex()


def _parameters(params: NativeParameters) -> list[str]:
    """The lines of the ``dp_params`` initialiser, one field a line, with its unit."""
    lines = []
    for name, _ in NativeParameters._fields_:
        value = getattr(params, name)
        if name in _ENUMS:
            text = _ENUMS[name][value]
            comment = name
        elif isinstance(value, int):
            text, comment = str(value), name
        elif hasattr(value, "__len__"):
            text = "{" + ", ".join(_number(x) for x in value) + "}"
            comment = f"{name} = ({', '.join(f'{x:.6g}' for x in value)})"
        else:
            text, comment = _number(value), f"{name} = {value:.6g}"
        unit = _UNITS.get(name)
        lines.append(f"    {text}, /* {comment}{f' [{unit}]' if unit else ''} */")
    return lines


def export_controller(controller: Controller, label: str, sample_period: float,
                      out: str | Path, source: str) -> Export:
    """Write ``controller`` (its C form at ``sample_period``) as C into ``out``.

    ``source`` says where its parameters come from (a study file, or the paper's
    scenario), for the files' comments.

    Raises:
        ParameterError: for a controller without a C form (a user's, or computed torque,
            which needs the robot's dynamics: it runs in the compiled loop through the
            kernel, not as plain C).

    """
    fields = controller.native_parameters()
    if fields is None:
        raise ParameterError("--controller", label,
                             "a controller with a C form (a built-in kind: pd, "
                             "virtual_sensor, sto_filtered, levant_third_order, linear_eso, "
                             "time_delay); computed torque needs the robot's dynamics, and a "
                             "user's controller its own code")
    params = NativeParameters.of(fields, sample_period)
    name = c_name(label)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ParameterError("--out", str(out), "a folder to write into (this is a file)")
    out.mkdir(parents=True, exist_ok=True)
    kind = _KIND_NAMES[params.kind]
    header = f"""/* {name}: the controller '{label}' of delta-pin ({kind}), exported as C.
 *
 * Parameters from {source}, sample period {sample_period:g} s. The controller itself is
 * dp_controllers.c, the same source delta-pin's compiled loop runs. Call {name}_init once,
 * {name}_reset at the start of each run, and {name}_step once a sample with the measured
 * angles and the reference; see dp_controllers.h for the units. Written by
 * `delta-pin export`.
 */
#ifndef {name.upper()}_H
#define {name.upper()}_H

#include "dp_controllers.h"

#ifdef __cplusplus
extern "C" {{
#endif

/* The parameters, exact (C99 hexadecimal literals; the decimal value in each comment). */
extern const dp_params {name}_params;

/* Set up `c` for a run; 0, or dp_controller_init's negative status. */
int {name}_init(dp_controller* c);

/* Back to the initial state for a new run. */
void {name}_reset(dp_controller* c);

/* One sample: theta, theta_d, theta_dot_d, theta_ddot_d (3 each) in, tau (3) out [N m];
 * 0, or 1 when a torque is not finite. */
int {name}_step(dp_controller* c, double t, const double* theta, const double* theta_d,
                const double* theta_dot_d, const double* theta_ddot_d, double* tau);

#ifdef __cplusplus
}}
#endif

#endif
"""
    body = "\n".join([
        f"/* {name}: see {name}.h. Written by `delta-pin export`. */",
        f'#include "{name}.h"', "",
        f"const dp_params {name}_params = {{", *_parameters(params), "};", "",
        f"int {name}_init(dp_controller* c) {{ return dp_controller_init(c, &{name}_params); }}",
        "",
        f"void {name}_reset(dp_controller* c) {{ dp_controller_reset(c); }}", "",
        f"int {name}_step(dp_controller* c, double t, const double* theta, "
        "const double* theta_d,",
        "                const double* theta_dot_d, const double* theta_ddot_d, "
        "double* tau) {",
        "  return dp_controller_step(c, t, theta, theta_d, theta_dot_d, theta_ddot_d, tau);",
        "}", ""])
    files = {f"{name}.h": header, f"{name}.c": body}
    for source_file in ("dp_controllers.h", "dp_controllers.c"):
        files[source_file] = (_SOURCES / source_file).read_text()
    for template in ("replay.c", "Makefile"):
        files[template] = (_TEMPLATES / template).read_text().replace("@LABEL@", name)
    written = tuple(write_atomically(out / filename, text) for filename, text in files.items())
    return Export(name, written)


def export_study_controller(label: str, out: str | Path, config=None) -> Export:
    """Export ``label`` of a study (:class:`~delta_pin.study.StudyConfig`), at its nominal point.

    Without ``config``, the paper's scenario with one of the named controllers
    (:data:`delta_pin.controllers.NAMED`): its gains and 1 ms period.

    Raises:
        ParameterError: for an unknown label (the message lists the choices), or a
            controller without a C form.

    """
    from ..controllers import NAMED
    from ..study.config import parse_config
    from ..study.execution import nominal_controller

    if config is None:
        if label not in NAMED:
            raise ParameterError("--controller", label, f"one of the named controllers "
                                                        f"{sorted(NAMED)} (or give --config)")
        config = parse_config({"study": {"name": "paper", "controllers": [label]},
                               "sweep": [{"kind": "noise", "levels": [1e-3]}]})
        source = "the paper's scenario (Section 6)"
    else:
        source = f"the study {config.name!r} ({config.source or 'built in Python'})"
    controller, period = nominal_controller(config, label)
    return export_controller(controller, label, period, out, source)
