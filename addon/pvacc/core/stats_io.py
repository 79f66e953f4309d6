"""Per-cell result tables: CSV and JSON export (pure Python, no bpy)."""
import csv
import io
import json
import math

# The per-cell fields of the stable CLI/JSON contract, in table order.
CELL_FIELDS = ("object", "cell", "faces", "area", "acc_mean", "acc_mean_stderr", "acc_min",
               "acc_max", "acc_min_over_max", "mad_g", "sf_mean")

HEADERS = {"object": "object", "cell": "cell", "faces": "faces", "area": "area m2",
           "acc_mean": "Acc mean", "acc_mean_stderr": "+- stderr", "acc_min": "min",
           "acc_max": "max", "acc_min_over_max": "min/max", "mad_g": "MAD/G %",
           "sf_mean": "SF mean"}


def _clean(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def cells_to_csv(cells, fileobj=None):
    """Writes the cells (dicts with CELL_FIELDS) as CSV; returns the text if no
    file object is given."""
    out = fileobj or io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(CELL_FIELDS)
    for c in cells:
        w.writerow([c.get(f) if not isinstance(c.get(f), float) else repr(c.get(f))
                    for f in CELL_FIELDS])
    if fileobj is None:
        return out.getvalue()
    return None


def to_json(report, fileobj=None):
    def clean(o):
        if isinstance(o, dict):   # keys with a leading underscore are private (not reported)
            return {k: clean(v) for k, v in o.items() if not str(k).startswith("_")}
        if isinstance(o, (list, tuple)):
            return [clean(v) for v in o]
        return _clean(o)
    text = json.dumps(clean(report), indent=2, sort_keys=False)
    if fileobj is None:
        return text
    fileobj.write(text + "\n")
    return None


def format_table(cells):
    """A fixed-width text table of the cells, for the terminal."""
    rows = [["object", "cell", "faces", "area m2", "Acc mean", "+- stderr", "min", "max",
             "min/max", "MAD/G %", "SF mean"]]
    for c in cells:
        rows.append([str(c["object"]), str(c["cell"]), str(c["faces"]), "%.6g" % c["area"],
                     "%.4f" % c["acc_mean"], "%.4f" % c["acc_mean_stderr"],
                     "%.4f" % c["acc_min"], "%.4f" % c["acc_max"],
                     "%.4f" % c["acc_min_over_max"], "%.3f" % c["mad_g"],
                     "%.4f" % c["sf_mean"]])
    return _fixed_width(rows)


def format_irradiation_table(cells):
    """Weather bakes: each cell's period irradiation, unshaded value, shading
    factor and months, for the terminal."""
    rows = [["object", "cell", "H kWh/m2", "+- stderr", "open kWh/m2", "SF period"]
            + ["%d" % m for m in range(1, 13)]]
    for c in cells:
        rows.append([str(c["object"]), str(c["cell"]), "%.2f" % c["irradiation_kwh_m2"],
                     "%.2f" % c["irradiation_kwh_m2_stderr"], "%.2f" % c["irradiation_open_kwh_m2"],
                     "%.4f" % c["sf_period"]] + ["%.1f" % v for v in c["monthly_kwh_m2"]])
    return _fixed_width(rows)


def _fixed_width(rows):
    """Rows of strings as columns: the first left-aligned, the others right,
    a rule under the header."""
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = []
    for k, r in enumerate(rows):
        lines.append("  ".join(s.ljust(widths[i]) if i == 0 else s.rjust(widths[i])
                               for i, s in enumerate(r)))
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)
