"""The two G-code dialects: the command text of start, per-path events and end, nothing else.

``hyrel-30m`` (Hyrel System 30M, Repetrel host, ROBO25 motion-controller firmware). Sources: the
Hyrel wiki "Gcode" and "Flow Rate" pages (hyrel3d.com/wiki) and the firmware's M-code handlers
(Hyrel ROBO25 ``MCode.c``, public on GitHub), cross-checked with the lab's own Vector Slicer Hyrel
writer. Every command emitted:

* ``G21`` millimetres; ``G90`` absolute coordinates.
* ``G28`` home (Repetrel sends X and Y to the physical home; Z stays where the operator set it).
* ``M6 T<tool> O1 X<x> Y<y> Z<z>`` tool offsets: select the head and load offset register 1 (register 0
  is fixed at zero in the firmware) with ``profile.tool_offset_mm`` (default zero: bed coordinates are
  the head's coordinates).
* ``M109 T<tool> S<°C>`` head temperature, wait until reached; ``M104 T<tool> S0`` heater off.
* ``M221 T<tool> W<width mm> Z<layer mm> S<multiplier> P<pulses per µl>`` flow: Repetrel
  meters W·Z·S µl per mm of every printing move itself (wiki "Flow Rate"; firmware M758 confirms that
  P is "steps per micro liter", as the lab's writer uses with 1297 for a KRA2 head; the wiki's prose
  says pulses per nl, the firmware source is taken as authoritative). Set at the start with the first
  layer's height, and again before layer 1 where the layer height differs (set once with the layer
  height, a 0.1 mm first layer under 0.3 mm layers got three times its ink, fuzz round 12).
* ``G1 X Y F<mm/min> E1`` a printing move: on/off extrusion, E1 only marks the move as printing.
* ``G0 X Y [Z] F<mm/min>`` travel and Z-hop moves (never with E).
* ``M722 T<tool> S<pulses/s> E<pulses> P<ms>`` prime parameters before each path and
  ``M721 T<tool> S<pulses/s> E<pulses> P<ms>`` unprime parameters after it: S is the pulse rate, E the
  number of pulses, P the preamble (lead) time in ms (firmware range 0..5000 for prime, −5000..5000
  for unprime). Without the ``I`` (immediate) argument the firmware stores the values and the head
  primes/unprimes by itself when printing starts/stops, so each path gets its own priming without a
  double prime. E = round(duration · rate), P = duration in ms.
* ``M106 T<tool> S100`` / ``M106 T<tool> S0`` UV array on / off (the head's switched auxiliary output;
  the firmware reads M106 S as percent). Emitted only when ``profile.uv``.
* ``M18`` motors off; ``M30`` end of program.

``marlin`` (E-axis syringe pump under Marlin or Klipper; only commands in Klipper's list of standard
G-codes): ``G90`` absolute XYZ, ``M83`` relative E, ``G92 E0`` reset E, ``M140``/``M190`` bed (only
if ``bed_temp_c > 0``), ``M104``/``M109`` nozzle (wait before any extrusion), ``G28`` home,
``G0`` travel/Z-hop, ``G1 X Y E F`` print, ``G28 X Y`` park at the end, ``G1 E<+> F`` priming as a stationary extrusion lasting
``priming_s`` (it also undoes the suck-back), ``G1 E<−retract_mm> F`` suck-back lasting
``unpriming_s``, ``M106 S255``/``M107`` UV through the fan output (only if ``profile.uv``), ``M84``
motors off. No ``G21`` (Klipper's list lacks it; both firmwares default to mm) and no ``M30``
(Marlin reads it as "delete SD file").
"""
from __future__ import annotations

import numpy as np

from .fmt import format_fixed, format_scaled
from .fmt import format_number as num
from .profiles import PrinterProfile


def start_lines(profile: PrinterProfile, *, line_width_mm: float, layer_height_mm: float) -> list[str]:
    t = profile.tool
    if profile.dialect == "hyrel-30m":
        lines = ["G21 ; units: millimetres", "G90 ; absolute coordinates", "G28 ; home X and Y",
                 f"M6 T{t} O1 X{num(profile.tool_offset_mm[0], 3)} Y{num(profile.tool_offset_mm[1], 3)} "
                 f"Z{num(profile.tool_offset_mm[2], 3)} ; tool {t}: offsets in register 1",
                 f"M109 T{t} S{num(profile.nozzle_temp_c, 1)} ; heat the head and wait",
                 hyrel_flow_line(profile, line_width_mm, layer_height_mm)]
        if profile.uv:
            lines.append(f"M106 T{t} S100 ; UV array on")
        return lines
    lines = ["G90 ; absolute coordinates", "M83 ; relative extrusion (E is plunger travel in mm)"]
    if profile.bed_temp_c > 0:
        lines += [f"M140 S{num(profile.bed_temp_c, 1)} ; bed heater", f"M190 S{num(profile.bed_temp_c, 1)} ; wait for the bed"]
    lines += [f"M104 S{num(profile.nozzle_temp_c, 1)} ; syringe heater", f"M109 S{num(profile.nozzle_temp_c, 1)} ; wait for the syringe",
              "G28 ; home all axes", "G92 E0 ; reset the plunger position"]
    if profile.uv:
        lines.append("M106 S255 ; UV array on (fan output)")
    return lines


def hyrel_flow_line(profile: PrinterProfile, line_width_mm: float, layer_height_mm: float) -> str:
    """The ``M221`` flow line for a layer of ``layer_height_mm``."""
    return (f"M221 T{profile.tool} W{num(line_width_mm, 4)} Z{num(layer_height_mm, 4)} "
            f"S{num(profile.flow_multiplier, 4)} P{num(profile.pulses_per_ul, 3)} "
            "; flow: width, layer height, multiplier, pulses per ul")


def end_lines(profile: PrinterProfile) -> list[str]:
    t = profile.tool
    if profile.dialect == "hyrel-30m":
        lines = []
        if profile.uv:
            lines.append(f"M106 T{t} S0 ; UV array off")
        return lines + [f"M104 T{t} S0 ; head heater off", "G28 ; home X and Y", "M18 ; motors off", "M30 ; end of program"]
    lines = []
    if profile.uv:
        lines.append("M107 ; UV array off")
    if profile.bed_temp_c > 0:
        lines.append("M140 S0 ; bed heater off")
    return lines + ["M104 S0 ; syringe heater off", "G28 X Y ; home X and Y", "M84 ; motors off"]


def hyrel_prime_lines(profile: PrinterProfile, pulses: np.ndarray, priming_s: np.ndarray) -> np.ndarray:
    """One ``M722`` line per path (object array), vectorised: pulses and preamble ms per path."""
    head = f"M722 T{profile.tool} S{num(profile.priming_rate_pulses_s, 3)} E"
    return (head + format_scaled(np.asarray(pulses, dtype=np.int64), 0) + " P"
            + format_fixed(np.asarray(priming_s, dtype=float) * 1000.0, 1) + " ; prime")


def hyrel_unprime_line(profile: PrinterProfile, pulses: int) -> str:
    return (f"M721 T{profile.tool} S{num(profile.priming_rate_pulses_s, 3)} E{int(pulses)} "
            f"P{num(profile.unpriming_s * 1000.0, 1)} ; unprime")
