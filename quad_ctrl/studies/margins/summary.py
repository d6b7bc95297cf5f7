"""The terminal lines of the ``margins`` block (each number with what it is)."""

from __future__ import annotations

from typing import Any

from quad_ctrl.studies.margins.loop import AXES

__all__ = ["margin_lines"]


def _f(v: float | None, spec: str) -> str:
    return "n/a" if v is None else format(v, spec)


def margin_lines(m: dict[str, Any]) -> list[str]:
    """One header line and one line per axis: the margins of the linearised loop."""
    if not m.get("linearised"):
        return [f"margins: n/a ({m['reason']})"]
    lines = [
        f"margins [of the engine's linearisation about hover, loop broken at the plant input "
        f"(torque) per axis, {m['time_domain']}]:"
    ]
    for ax in AXES:
        a = m["axes"][ax]
        lines.append(
            f"  {ax}: gain margin {_f(a['gain_margin_db'], '.3g')} dB, phase margin "
            f"{_f(a['phase_margin_deg'], '.3g')} deg at {_f(a['crossover_hz'], '.3g')} Hz, delay "
            f"margin {_f(a['delay_margin_s'], '.3g')} s, Ms {_f(a['sensitivity_peak'], '.4g')}, "
            f"Mt {_f(a['complementary_sensitivity_peak'], '.4g')}, bandwidth (-3 dB of T) "
            f"{_f(a['bandwidth_hz'], '.3g')} Hz"
        )
    d = m.get("disk_margin") or {}
    if d.get("alpha") is not None:
        lines.append(
            f"  MIMO disk margin (all three inputs at once, balanced) alpha {d['alpha']:.3g}: "
            f"gain {_f(d['gain_margin_db'], '.3g')} dB with phase {d['phase_margin_deg']:.3g} "
            "deg together [certificate of the linearised loop]"
        )
    g = m.get("engine_hinf_norm")
    lines.append(
        f"  engine-linearised H-inf norm d -> z: {_f(g, '.4g')}"
        + (f" at {m['engine_hinf_freq_hz']:.3g} Hz [reference value]" if g is not None else "")
    )
    return lines
