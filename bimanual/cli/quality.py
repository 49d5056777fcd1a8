"""`bimanual quality`: the grasp quality of contact sets given as JSON (no robot needed)."""

from __future__ import annotations

import argparse
import json
from importlib import resources
from pathlib import Path

from bimanual.cli.common import read_json

EXAMPLE_GRASP = "example_grasp.json"

QUALITY_HELP = """\
Grasp quality of one contact set, or of a JSON list of them (then the output is a list in
the same order). A contact set:

  {"contacts": [{"position": [x, y, z], "normal": [nx, ny, nz], "actuator": 0}, ...],
   "friction": 0.5, "center_of_mass": [0, 0, 0], "torque_scale": 0.1,
   "cone_edges": 8, "force_limits": [1.0, ...], "direction": [fx, fy, fz, tx, ty, tz]}

Only "contacts" and "friction" are required. Positions in metres, normals point into the
object, force limits in newtons (default 1): they bound each contact's normal force
(Sundaram et al.'s realizable normal force), or its magnitude with "force_limit_kind":
"magnitude". Missing actuators mean one actuator per contact. Defaults: center_of_mass =
origin; torque_scale rho = the largest distance from the centre of mass to a contact (give
the object's radius when you know it); cone_edges = 8 (0 = exact circular cones). A contact
may override "friction", and give "torsional_friction" (soft finger, metres), "force_limit",
"link" and "finger" (contacts of one finger make one polygon vertex; the first three fingers
span the polygon's plane). "wrench" (an external wrench, N and N m) adds Q_C3; "object" (a
catalogue object) adds Q-alpha - Q-alpha_OWS along "direction".

Reported: force closure; Q-epsilon of GWS_S (sum of forces limited), GWS_F (each contact
limited) and GWS_U (each actuator limited); Q-alpha along "direction" when given; the
metrics Q_A1, Q_A2, Q_A3, Q_B1, Q_B3, Q_C1, Q_C2 (the characterisation paper's Table 1;
unit force magnitudes, as the paper defines them) and their grades against the published
thresholds (Table 7, percentiles; grades of Table 5). Without FILE, the bundled example grasp
is analysed.
"""


def format_table(report: dict) -> str:
    lines = []
    if "name" in report:
        lines.append(f"grasp: {report['name']}")
    lines.append(f"contacts: {report['contacts']}, actuators: {report['actuators']}, "
                 f"torque scale rho: {report['torque_scale']:.6g} m, cone edges: "
                 f"{report['cone_edges'] or 'exact'}, force limits bound the {report['force_limit_kind']} force")
    lines.append(f"force closure: {'yes' if report['force_closure'] else 'no'}")
    lines.append(f"{'':12}{'GWS_S':>12}{'GWS_F':>12}{'GWS_U':>12}")
    lines.append(f"{'epsilon':12}" + "".join(f"{report['epsilon'][k]:12.6g}" for k in "SFU"))
    if "q_alpha" in report:
        lines.append(f"{'Q-alpha':12}" + "".join(f"{report['q_alpha'][k]:12.6g}" for k in "SFU"))
    if "q_alpha_relative" in report:
        lines.append(f"{'- Q-a_OWS':12}" + "".join(f"{report['q_alpha_relative'][k]:12.6g}" for k in "SFU")
                     + f"   (Q-alpha_OWS of {report['object']}: {report['q_alpha_ows']:.6g})")
    lines.append(f"{'metric':12}{'value':>12}  grade")
    for name, value in report["metrics"].items():
        lines.append(f"{name:12}{value:12.6g}  {report['grades'].get(name, '')}")
    return "\n".join(lines)


def run(args) -> int:
    from bimanual.grasp.evaluate import evaluate_json

    if args.file is None:
        spec = json.loads(resources.files("bimanual.data").joinpath(EXAMPLE_GRASP).read_text())
    else:
        spec = read_json(Path(args.file))
    if isinstance(spec, list):
        if not spec:
            from bimanual.errors import InvalidInputError
            raise InvalidInputError("the file holds an empty list of contact sets")
        reports = []
        for index, item in enumerate(spec):
            try:
                reports.append(evaluate_json(item))
            except Exception as error:
                error.args = (f"contact set {index}: {error}",)
                raise
        output = reports
    else:
        output = evaluate_json(spec)
    if args.json:
        print(json.dumps(output, indent=2))
    else:
        print("\n\n".join(format_table(r) for r in (output if isinstance(output, list) else [output])))
    return 0



def add_commands(commands) -> None:
    quality = commands.add_parser("quality", help="grasp quality of contact sets (no robot needed)",
                                  description=QUALITY_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    quality.add_argument("file", nargs="?", metavar="FILE.json", help="contact set(s); default: the bundled example")
    quality.add_argument("--json", action="store_true", help="print JSON instead of a table")
    quality.set_defaults(run=run)

