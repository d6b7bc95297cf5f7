"""Scenario files (TOML): the strict schema, loading, and error messages with file, key and line.

A scenario is data: it is parsed with :mod:`tomllib` and validated by pydantic in strict mode
(no coercion of ``"0.002"`` or ``true`` into numbers, no unknown keys, no NaN/inf). Nothing in it
is evaluated or unpickled. Every error is a :class:`~quad_ctrl.errors.ConfigError` whose message
names the file, the key path, the bad value and, where it can be found, the line.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from quad_ctrl.controllers import CONTROLLERS, ControllerParams
from quad_ctrl.disturbances import DISTURBANCES, DisturbanceParams
from quad_ctrl.errors import ConfigError, UnknownPluginError

__all__ = ["Scenario", "ScenarioFile", "load_scenario", "parse_scenario", "scenario_from_data"]

Positive = Annotated[float, Field(gt=0)]
NonNeg = Annotated[float, Field(ge=0)]
Vec3 = tuple[float, float, float]
_MAX_BYTES = 1_000_000


class _Strict(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid", frozen=True, allow_inf_nan=False)


class Physics(_Strict):
    """``[physics]``: the MuJoCo integration."""

    timestep: Positive = Field(le=0.1, description="physics step h [s]")
    integrator: Literal["RK4", "Euler", "implicit", "implicitfast"] = Field(
        default="RK4", description="MuJoCo integrator"
    )


class Control(_Strict):
    """``[control]``: the controller's sampling."""

    period: Positive = Field(
        le=1.0, description="control period [s]; a whole multiple of physics.timestep (ZOH)"
    )


class Vehicle(_Strict):
    """``[vehicle]``: mount and actuation."""

    mount: Literal["stand", "free"] = Field(
        description="'stand': ball joint at the CoM (pure attitude); 'free': free flight"
    )
    actuation: Literal["torque", "rotors"] = Field(
        description="'torque': ideal body torque at the CoM; 'rotors': four thrust rotors + mixer"
    )
    collective_thrust: Positive | None = Field(
        default=None, description="collective thrust for 'rotors' [N]; default: hover m g"
    )


class Plant(_Strict):
    """``[plant]``: the simulated vehicle's inertia and payload (the controller keeps its J)."""

    inertia_scale: Positive | tuple[Positive, Positive, Positive] = Field(
        default=1.0, description="factor(s) on the MJCF inertia (x, y, z) [-]"
    )
    inertia: tuple[Positive, Positive, Positive] | None = Field(
        default=None, description="explicit plant diagonal inertia [kg m^2]; overrides the MJCF"
    )
    payload_mass: Annotated[float, Field(ge=0, le=5)] = Field(
        default=0.0, description="point payload rigidly attached to the body [kg] (MjSpec edit)"
    )
    payload_offset: Vec3 = Field(
        default=(0.0, 0.0, 0.0),
        description="payload position in the body frame [m] (moves the CoM off the pivot)",
    )

    @model_validator(mode="after")
    def _exclusive(self) -> Plant:
        if self.inertia is not None and self.inertia_scale != 1.0:
            raise ValueError("@inertia: give plant.inertia or plant.inertia_scale, not both")
        return self

    def scale3(self) -> Vec3:
        """inertia_scale as three factors."""
        s = self.inertia_scale
        return (s, s, s) if isinstance(s, float | int) else s


class Initial(_Strict):
    """``[initial]``: initial attitude and rate."""

    euler_zyx: Vec3 = Field(
        default=(0.0, 0.0, 0.0), description="[yaw, pitch, roll] ZYX angles (paper's eta) [rad]"
    )
    euler_rates_zyx: Vec3 | None = Field(
        default=None,
        description="[yaw, pitch, roll] rates (paper's eta-dot) [rad/s], converted by W(eta)",
    )
    omega_body: Vec3 | None = Field(
        default=None, description="body rate (x, y, z) [rad/s]; exclusive with euler_rates_zyx"
    )

    @model_validator(mode="after")
    def _exclusive(self) -> Initial:
        if self.euler_rates_zyx is not None and self.omega_body is not None:
            raise ValueError(
                "@omega_body: give initial.euler_rates_zyx or initial.omega_body, not both"
            )
        return self


class Reference(_Strict):
    """``[reference]``: the attitude reference (identity by default), optionally a step."""

    euler_zyx: Vec3 = Field(
        default=(0.0, 0.0, 0.0), description="[yaw, pitch, roll] reference after t_step [rad]"
    )
    t_step: NonNeg = Field(default=0.0, description="time the reference steps to euler_zyx [s]")


class Rotors(_Strict):
    """``[rotors]``: rotor dynamics and allocation (actuation = 'rotors')."""

    time_constant: NonNeg | None = Field(
        default=None, le=1.0, description="first-order motor lag [s]; 0: none; default: the MJCF's"
    )
    delay: NonNeg = Field(
        default=0.0, le=0.5, description="transport delay of the rotor command [s] (whole steps)"
    )
    mixer: Literal["clip", "prioritized"] = Field(
        default="clip",
        description="'clip': pseudo-inverse + clipping; 'prioritized': roll/pitch first",
    )


class Fault(_Strict):
    """``[[faults]]``: a rotor loss of effectiveness injected at a time."""

    type: Literal["rotor_loss"] = Field(description="fault kind")
    rotor: Annotated[int, Field(ge=1, le=4)] = Field(description="rotor number 1..4")
    effectiveness: Annotated[float, Field(ge=0, le=1)] = Field(
        description="remaining thrust fraction [-] (0: rotor off)"
    )
    t: NonNeg = Field(description="injection time [s]")


class Sensors(_Strict):
    """``[sensors]``: seeded sensor noise and the attitude estimator (MuJoCo applies none)."""

    gyro_noise_std: NonNeg = Field(
        default=0.0, le=10, description="white gyro noise per axis [rad/s]"
    )
    gyro_bias: Vec3 = Field(default=(0.0, 0.0, 0.0), description="constant gyro bias [rad/s]")
    delay: NonNeg = Field(
        default=0.0, le=0.5, description="delay of gyro, accelerometer and attitude sensor [s]"
    )
    gyro_bias_std: NonNeg = Field(
        default=0.0, le=1, description="random constant gyro bias drawn per run [rad/s]"
    )
    attitude_noise_std: NonNeg = Field(
        default=0.0, le=1, description="attitude-sensor noise, rotation angle per axis [rad]"
    )
    accel_noise_std: NonNeg = Field(default=0.0, le=50, description="accelerometer noise [m/s^2]")
    estimator: Literal["none", "complementary"] = Field(
        default="none",
        description="'none': the controller gets the (noisy) attitude sensor; 'complementary': a "
        "complementary filter of the gyro with accelerometer and attitude-sensor aids",
    )
    k_acc: NonNeg = Field(
        default=1.0, le=100, description="accelerometer tilt-aid gain [1/s] (0 in free flight)"
    )
    k_att: NonNeg = Field(default=0.5, le=100, description="attitude-sensor aid gain [1/s]")


class Altitude(_Strict):
    """``[altitude]``: outer altitude hold for free flight (collective thrust, tilt-compensated)."""

    z_ref: float = Field(default=1.0, ge=0, le=100, description="altitude to hold [m]")
    kp: NonNeg = Field(default=4.0, le=1000, description="altitude gain [1/s^2]")
    kd: NonNeg = Field(default=3.0, le=1000, description="vertical-velocity gain [1/s]")
    ki: NonNeg = Field(default=2.0, le=1000, description="integral gain [1/s^3]")


class RateLoop(_Strict):
    """``[rate_loop]``: the inner body-rate loop for controllers that command rates."""

    k_rate: tuple[Positive, Positive, Positive] = Field(
        default=(20.0, 20.0, 20.0), description="rate-loop bandwidth per axis [1/s]"
    )
    inertia: tuple[Positive, Positive, Positive] = Field(
        default=(0.0042, 0.0042, 0.0084), description="inertia the rate loop assumes [kg m^2]"
    )


class Acceptance(_Strict):
    """``[acceptance]``: criteria every controller's run is checked against (exit 1 if failed)."""

    max_att_err: Positive | None = Field(
        default=None, description="peak attitude error limit [rad]"
    )
    max_att_err_after: NonNeg = Field(
        default=0.0, description="evaluate max_att_err from this time on [s] (e.g. after a step)"
    )
    max_final_error: Positive | None = Field(
        default=None, description="final attitude error limit [rad]"
    )
    max_settling_time: Positive | None = Field(default=None, description="settling-time limit [s]")
    max_time_saturated: NonNeg | None = Field(
        default=None, description="limit on time with a saturated rotor [s]"
    )
    max_altitude_error: Positive | None = Field(
        default=None, description="peak |z - z_ref| limit in free flight [m]"
    )


class Limits(_Strict):
    """``[limits]``: the health envelope."""

    omega_max: Positive = Field(
        default=100.0, description="body-rate magnitude that ends a run as out_of_envelope [rad/s]"
    )


class MetricsCfg(_Strict):
    """``[metrics]``: metric settings."""

    settling_band: Positive = Field(
        default=0.02, le=math.pi, description="attitude-error band for settling_time [rad]"
    )


class ScenarioFile(_Strict):
    """The top level of a scenario file (controller and disturbance tables validated apart)."""

    name: str | None = Field(
        default=None,
        min_length=1,
        max_length=64,
        pattern=r"^[A-Za-z0-9_.-]+$",
        description="scenario name (default: file stem); names the default output folder",
    )
    description: str = Field(default="", max_length=4000, description="free text")
    seed: int = Field(ge=0, le=2**63 - 1, description="seed of the scenario's random generator")
    duration: Positive = Field(le=1e5, description="simulated time [s]")
    physics: Physics
    control: Control
    vehicle: Vehicle
    plant: Plant = Plant()
    initial: Initial = Initial()
    limits: Limits = Limits()
    metrics: MetricsCfg = MetricsCfg()
    reference: Reference = Reference()
    rotors: Rotors = Rotors()
    faults: tuple[Fault, ...] = Field(default=(), description="[[faults]]: injected faults")
    sensors: Sensors = Sensors()
    altitude: Altitude | None = Field(
        default=None,
        description="[altitude]: altitude hold (required for mount = 'free' with rotors)",
    )
    acceptance: Acceptance = Acceptance()
    rate_loop: RateLoop = RateLoop()
    controllers: dict[str, dict[str, Any]] = Field(
        min_length=1,
        description="[controllers.<label>]: one table per controller to run; key 'controller' "
        "names the registered controller (default: the label), the rest are its parameters",
    )
    disturbances: tuple[dict[str, Any], ...] = Field(
        default=(), description="[[disturbances]]: summed; each has 'type', 'frame' and params"
    )

    @model_validator(mode="after")
    def _timing(self) -> ScenarioFile:
        ratio = self.control.period / self.physics.timestep
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise ValueError(
                f"@control.period: {self.control.period} s is not a whole multiple of "
                f"physics.timestep = {self.physics.timestep} s"
            )
        if self.duration < self.control.period:
            raise ValueError(
                f"@duration: {self.duration} s is shorter than "
                f"control.period = {self.control.period} s"
            )
        if self.faults and self.vehicle.actuation != "rotors":
            raise ValueError("@faults: rotor faults need actuation = 'rotors'")
        for f in self.faults:
            if f.t >= self.duration:
                raise ValueError(
                    f"@faults: fault at t = {f.t} s is after duration = {self.duration} s"
                )
        if self.altitude is not None and (
            self.vehicle.mount != "free" or self.vehicle.actuation != "rotors"
        ):
            raise ValueError(
                "@altitude: the altitude hold needs mount = 'free' and actuation = 'rotors'"
            )
        if (
            self.vehicle.mount == "free"
            and self.vehicle.actuation == "rotors"
            and self.altitude is None
        ):
            raise ValueError(
                "@altitude: free flight through rotors needs an [altitude] table (altitude hold)"
            )
        if self.vehicle.collective_thrust is not None and self.vehicle.actuation != "rotors":
            raise ValueError(
                "@vehicle.collective_thrust: applies only to actuation = 'rotors' "
                f"(got {self.vehicle.collective_thrust})"
            )
        return self


@dataclass(frozen=True)
class ControllerSpec:
    """One controller entry: its label, registered name, class and validated params."""

    label: str
    name: str
    cls: type
    params: ControllerParams


@dataclass(frozen=True)
class DisturbanceSpec:
    """One disturbance entry: registered name, class and validated params."""

    name: str
    cls: type
    params: DisturbanceParams


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Attributes:
        file: the validated top-level tables.
        controllers: controller entries in file order.
        disturbances: disturbance entries in file order.
        source: the file path ("<string>" when parsed from text).
        text: the file's text.
    """

    file: ScenarioFile
    controllers: tuple[ControllerSpec, ...]
    disturbances: tuple[DisturbanceSpec, ...]
    source: str = "<string>"
    text: str = ""
    raw: dict[str, Any] = field(default_factory=dict)

    @property
    def name(self) -> str:
        """Scenario name (the file's ``name`` or its stem)."""
        if self.file.name:
            return self.file.name
        return Path(self.source).stem if self.source != "<string>" else "scenario"

    @property
    def n_sub(self) -> int:
        """Physics steps per control period."""
        return round(self.file.control.period / self.file.physics.timestep)

    @property
    def n_steps(self) -> int:
        """Physics steps in the run (duration rounded down to whole control periods)."""
        n_ctrl = math.floor(self.file.duration / self.file.control.period + 1e-9)
        return n_ctrl * self.n_sub

    def controller(self, label: str) -> ControllerSpec:
        """The entry labelled ``label`` (ConfigError listing the labels otherwise)."""
        for c in self.controllers:
            if c.label == label:
                return c
        raise UnknownPluginError(
            f"controller {label!r} is not in scenario {self.source}; "
            f"valid: {', '.join(c.label for c in self.controllers)}"
        )

    def disturbance_tracks(self, t: Any, rng: Any) -> tuple[Any, Any]:
        """The summed disturbances at times ``t`` [s]: (body (N, 3), world (N, 3)) [N m].

        Each model is built fresh and draws its random parameters from ``rng`` in file order.
        """
        from quad_ctrl.disturbances import sum_by_frame

        dists = [d.cls(d.params) for d in self.disturbances]
        for d in dists:
            d.reset(rng)
        return sum_by_frame(dists, t)

    def to_json(self) -> dict[str, Any]:
        """The parsed scenario as JSON-ready data (for summary.json)."""
        data = self.file.model_dump(mode="json")
        data["controllers"] = {
            c.label: {"controller": c.name, **c.params.model_dump(mode="json", by_alias=True)}
            for c in self.controllers
        }
        data["disturbances"] = [d.params.model_dump(mode="json") for d in self.disturbances]
        data["name"] = self.name
        return data


# --------------------------------------------------------------------------------------------
# loading


def _tuplify(obj: Any, depth: int = 0) -> Any:
    if depth > 64:
        raise ConfigError("nesting deeper than 64 levels")
    if isinstance(obj, dict):
        return {k: _tuplify(v, depth + 1) for k, v in obj.items()}
    if isinstance(obj, list):
        return tuple(_tuplify(v, depth + 1) for v in obj)
    return obj


def _short(value: Any) -> str:
    r = repr(value)
    return r if len(r) <= 60 else r[:40] + f"...<{len(r)} chars>"


_HEADER = re.compile(r"^\s*\[\[?\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")


def find_line(text: str, loc: tuple[str | int, ...]) -> int | None:
    """1-based line where key path ``loc`` is defined in TOML ``text`` (best effort)."""
    if not text or not loc:
        return None
    keys = [k for k in loc if isinstance(k, str)]
    if not keys:
        return None
    table: list[str] = []
    best: int | None = None
    for n, line in enumerate(text.splitlines(), start=1):
        m = _HEADER.match(line)
        if m:
            table = [p.strip().strip('"') for p in m.group(1).split(".")]
            if table == keys:
                best = best or n
            continue
        km = re.match(r"^\s*([A-Za-z0-9_\-\"]+)\s*=", line)
        if km:
            full = [*table, km.group(1).strip('"')]
            if full == keys:
                return n
            if best is None and full[: len(keys)] == keys:
                best = n
    if best is None and len(keys) > 1:
        return find_line(text, tuple(keys[:-1]))
    return best


def _fmt_loc(loc: tuple[str | int, ...]) -> str:
    out = ""
    for k in loc:
        out += f"[{k}]" if isinstance(k, int) else (f".{k}" if out else str(k))
    return out or "(top level)"


def _clean_loc(loc: tuple[Any, ...], data: Any) -> tuple[str | int, ...]:
    """Keep the parts of a pydantic error location that are real keys/indices of ``data``.

    pydantic inserts union-member tags (``constrained-float``, ``tuple[...]``) into locations;
    walking the parsed TOML keeps only what the user wrote.
    """
    out: list[str | int] = []
    node = data
    for part in loc:
        if isinstance(node, dict) and part in node:
            out.append(part)
            node = node[part]
        elif isinstance(node, tuple | list) and isinstance(part, int) and 0 <= part < len(node):
            out.append(part)
            node = node[part]
        elif isinstance(node, dict) and isinstance(part, str) and not ("[" in part or "-" in part):
            out.append(part)  # a missing required key
            node = None
        elif isinstance(node, tuple | list) and isinstance(part, int):
            out.append(part)  # a missing item
            node = None
    return tuple(out)


def _raise_validation(
    err: ValidationError,
    source: str,
    text: str,
    prefix: tuple[str | int, ...] = (),
    data: Any = None,
) -> None:
    raw = [
        (e, _clean_loc(tuple(x for x in e["loc"] if x != "__root__"), data)) for e in err.errors()
    ]
    # an unknown key usually explains a missing one (a typo): report it first; then the most
    # specific location (e.g. the bad item of a vector rather than the union as a whole)
    raw.sort(key=lambda el: (el[0]["type"] != "extra_forbidden", -len(el[1])))
    e, inner = raw[0]
    loc = prefix + inner
    kind = e["type"]
    text_msg = str(e["msg"])
    cross = re.match(r"^(?:Value error, )?@([\w.]+): (.*)$", text_msg, re.S)
    if cross:  # a cross-field rule names its own key path
        loc = prefix + tuple(cross.group(1).split("."))
    line = find_line(text, loc)
    where = f"{source}:{line}" if line else source
    if cross:
        msg = f"{_fmt_loc(loc)}: {cross.group(2)}"
    elif kind == "extra_forbidden":
        msg = f"{_fmt_loc(loc)}: unknown key (value {_short(e.get('input'))})"
    elif kind == "missing" and loc and isinstance(loc[-1], int):
        msg = f"{_fmt_loc(loc[:-1])}: too few items (item {loc[-1]} is missing)"
    elif kind == "missing":
        msg = f"{_fmt_loc(loc)}: required key is missing"
    elif kind in ("too_long", "too_short"):
        msg = f"{_fmt_loc(loc)}: {text_msg}"
    else:
        msg = f"{_fmt_loc(loc)}: {text_msg} (got {_short(e.get('input'))})"
    more = f" (and {len(raw) - 1} more error(s))" if len(raw) > 1 else ""
    raise ConfigError(f"{where}: {msg}{more}") from None


def parse_scenario(text: str, source: str = "<string>") -> Scenario:
    """Validate scenario ``text``; ``source`` names it in error messages."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: TOML syntax error: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{source}: TOML nesting too deep") from None
    except ValueError as exc:  # e.g. integers longer than Python's int-string limit
        raise ConfigError(f"{source}: TOML value rejected: {exc}") from None
    if not raw:
        raise ConfigError(f"{source}: scenario file is empty")
    return scenario_from_data(raw, source, text)


def scenario_from_data(raw: dict[str, Any], source: str = "<data>", text: str = "") -> Scenario:
    """Validate parsed scenario data (what tomllib returns); ``text``, if given, gives lines.

    Sweeps and analyses build their variants this way, with no TOML round trip.
    """
    data = _tuplify(raw)
    try:
        top = ScenarioFile.model_validate(data)
    except ValidationError as exc:
        _raise_validation(exc, source, text, data=data)
        raise  # unreachable
    _check_plant(top, source, text)
    ctrls = []
    for label, table in top.controllers.items():
        if not re.fullmatch(r"[A-Za-z0-9_-]{1,40}", label):
            raise ConfigError(
                f"{_where(source, text, ('controllers', label))}: controllers.{label}: "
                "label must be 1-40 letters, digits, '_' or '-'"
            )
        body = dict(table)
        name = body.pop("controller", label)
        if not isinstance(name, str):
            raise ConfigError(
                f"{_where(source, text, ('controllers', label, 'controller'))}: "
                f"controllers.{label}.controller: must be a string (got {_short(name)})"
            )
        try:
            cls = CONTROLLERS.get(name)
        except UnknownPluginError as exc:
            raise ConfigError(
                f"{_where(source, text, ('controllers', label))}: controllers.{label}: {exc}"
            ) from None
        try:
            params = cls.Params.model_validate(body)
        except ValidationError as exc:
            _raise_validation(exc, source, text, ("controllers", label), data=body)
            raise
        ctrls.append(ControllerSpec(label, name, cls, params))
    dists = []
    for i, table in enumerate(top.disturbances):
        kind = table.get("type")
        if not isinstance(kind, str):
            raise ConfigError(
                f"{_where(source, text, ('disturbances',))}: disturbances[{i}].type: required "
                f"string naming the disturbance; valid: {', '.join(DISTURBANCES.names())}"
            )
        try:
            cls = DISTURBANCES.get(kind)
        except UnknownPluginError as exc:
            raise ConfigError(
                f"{_where(source, text, ('disturbances', 'type'))}: disturbances[{i}].type: {exc}"
            ) from None
        try:
            params = cls.Params.model_validate(dict(table))
        except ValidationError as exc:
            _raise_validation(exc, source, text, ("disturbances", i), data=dict(table))
            raise
        if params.t_end is not None and params.t_end <= params.t_start:
            raise ConfigError(
                f"{_where(source, text, ('disturbances', 't_end'))}: disturbances[{i}].t_end: "
                f"must be after t_start = {params.t_start} (got {params.t_end})"
            )
        dists.append(DisturbanceSpec(kind, cls, params))
    return Scenario(top, tuple(ctrls), tuple(dists), source=source, text=text, raw=raw)


def _check_plant(top: ScenarioFile, source: str, text: str) -> None:
    """The plant inertia must be a physical rigid body (MuJoCo refuses A + B < C)."""
    from quad_ctrl.model import base_inertia

    plant = top.plant
    if plant.inertia is not None:
        j, key = tuple(plant.inertia), "plant.inertia"
    else:
        j = tuple(float(b * f) for b, f in zip(base_inertia(), plant.scale3(), strict=True))
        key = "plant.inertia_scale"
    a, b, c = j
    if a + b < c or a + c < b or b + c < a:
        raise ConfigError(
            f"{_where(source, text, tuple(key.split('.')))}: {key}: the plant inertia "
            f"{[round(x, 9) for x in j]} kg m^2 is not a rigid body (needs Jx + Jy >= Jz and "
            "every other pairing; MuJoCo refuses it)"
        )


def _where(source: str, text: str, loc: tuple[str | int, ...]) -> str:
    line = find_line(text, loc)
    return f"{source}:{line}" if line else source


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file (ConfigError on any problem, nothing else)."""
    p = Path(path)
    src = str(path)
    if not p.exists():
        raise ConfigError(f"{src}: scenario file not found")
    if p.is_dir():
        raise ConfigError(f"{src}: is a folder, not a scenario file")
    try:
        with p.open("rb") as fh:
            blob = fh.read(_MAX_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"{src}: cannot read: {exc.strerror}") from None
    if len(blob) > _MAX_BYTES:
        raise ConfigError(f"{src}: larger than {_MAX_BYTES} bytes; not a scenario")
    try:
        text = blob.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{src}: not UTF-8 text (byte {exc.start}: {exc.reason})") from None
    if not text.strip():
        raise ConfigError(f"{src}: scenario file is empty")
    return parse_scenario(text, src)
