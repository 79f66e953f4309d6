"""python3 -m pvacc.electrical --layout LAYOUT.json --irradiance IRR.csv --json OUT.json [--curves DIR]"""
import argparse
import sys

from . import LayoutError, report
from ..core.engine import PvaccError


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python3 -m pvacc.electrical",
                                 description="Module and string power of per-cell irradiance, hour by hour: "
                                             "the loss that mismatch (shading) causes and where it comes from.")
    ap.add_argument("--layout", required=True, help="LAYOUT.json: cells, bypass groups, modules, strings")
    ap.add_argument("--irradiance", required=True, help="IRR.csv: timestamp,<object>:<cell>,... in W/m2")
    ap.add_argument("--json", help="write the report (OUT.json) here")
    ap.add_argument("--curves", metavar="DIR", help="IV and PV curves (PNG) of the hours of largest loss")
    ap.add_argument("--threads", type=int, default=0, help="worker threads (0 = all cores)")
    a = ap.parse_args(argv)
    try:
        r = report(a.layout, a.irradiance, a.json, a.curves, a.threads)
    except (LayoutError, PvaccError, RuntimeError, OSError) as e:
        print("pvacc.electrical: error: %s" % e, file=sys.stderr)
        return 2
    print("%d hours: %.3f kWh (%.3f kWh at uniform irradiance), mismatch loss %.2f %%"
          % (len(r["hours"]), r["energy_kwh"], r["energy_uniform_kwh"], 100 * r["mismatch_loss"]))
    for p in r.get("_curves", []):
        print("curve:", p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
