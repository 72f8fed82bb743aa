"""What a study ran on, for its report: robot, chain, gains and their provenance, seeds.

A reader of a report should not need the study file to know whether the gains were tuned
(by which tuning, on what budget) or a hand rule, which robot and which sensor and
actuator chain the runs saw, and how to draw the same noise again.
"""

from __future__ import annotations

from .config import StudyConfig

#: The nominal settings that make up the sensor and actuator chain, as the report names them.
CHAIN = (("encoder_counts", "encoder counts a joint revolution", ""),
         ("measurement_delay", "measurement delay", " samples"),
         ("torque_limit", "torque limit", " N·m"),
         ("actuator_bandwidth", "actuator bandwidth", " Hz"))


def override_notes(config: StudyConfig) -> list[str]:
    """One sentence per included fragment that replaced the study's own controller table."""
    return [f"the included {source} replaces the study file's own [controllers.{label}] "
            "table" for label, source in config.overrides]


def robot_text(config: StudyConfig) -> str:
    """The robot in words: its source and the parameters that differ from Table II."""
    robot = config.setup.robot
    declared = config.raw.get("robot", {}) if isinstance(config.raw.get("robot"), dict) \
        else {}
    source = (f"the URDF {robot.urdf_source or 'given'}" if not robot.by_parameters
              else f"the robot file {declared['file']}" if "file" in declared
              else "Table II of the paper" if not robot.parameters
              else "Table II of the paper with the study's [robot] table")
    changed = "; ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
                        for k, v in robot.parameters)
    friction = "; ".join(f"{k} = {v}" for k, v in robot.friction)
    parts = [f"Robot: {source}"]
    if changed:
        parts.append(f"parameters that differ from Table II: {changed}")
    if friction:
        parts.append(f"friction that differs from Table I: {friction}")
    if robot.torque_limit is not None:
        parts.append(f"declared torque limits {', '.join(f'{t:g}' for t in robot.torque_limit)} "
                     "N·m")
    return "; ".join(parts) + "."


def chain_text(config: StudyConfig) -> str:
    """The nominal sensor and actuator chain and noise, in words."""
    nominal = dict(config.nominal)
    elements = [f"{name} {_number(nominal[key])}{unit}"
                for key, name, unit in CHAIN if nominal.get(key) not in (None, 0)]
    chain = "; ".join(elements) if elements else "ideal (exact encoders, no delay, unlimited " \
        "torque, instantaneous actuators)"
    return (f"Sensor and actuator chain at the nominal point: {chain}. Noise variance "
            f"{config.noise_variance:g} rad², sample period {config.sample_period:g} s, "
            f"scheme {config.scheme}.")


def _number(value: object) -> str:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return str(value)
    return f"{value:,}" if isinstance(value, int) else f"{value:g}"


def gains_text(config: StudyConfig, label: str) -> str:
    """A controller's gains and where they came from (a tuning, a fragment or a hand rule)."""
    spec = config.setup.controller(label)
    gains = ", ".join(f"{k} = {_number(v)}" for k, v in spec.resolved().items())
    tuned = dict(spec.tuned)
    replaced = dict(config.overrides).get(label)
    where = f"; from {replaced}, replacing the study's own table" if replaced else ""
    if tuned:
        budget = (f"{tuned.get('trials', '?')} trials of {len(tuned.get('seeds', ()))} seeds, "
                  f"sampler seed {tuned.get('sampler_seed', '?')}")
        repeats = (f", best of {tuned['repeats']} sampler seeds" if tuned.get("repeats")
                   else "")
        return (f"{label}: {config.describe_controller(label)} [{gains}]; tuned by "
                f"`{tuned.get('source', 'delta-pin tune')}` ({budget}{repeats}; error "
                f"{tuned.get('error_mm', float('nan')):.3f} mm at the nominal point){where}")
    return (f"{label}: {config.describe_controller(label)} [{gains}]; its hand rule (not "
            f"tuned){where}")


def seeds_text(config: StudyConfig) -> str:
    """How the runs' random draws follow from the study's seed."""
    return (f"Seeds: study seed {config.seed}; each run's noise seed and mismatch draws "
            "follow from it, the sweep, the cell and the replicate alone; the noise seed is "
            "the `seed` column of `results.csv`, so any run can be drawn again.")
