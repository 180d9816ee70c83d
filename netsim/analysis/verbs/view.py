"""``netsim view RUN`` -> RUN/report.html: one self-contained page of a run (images inlined as data
URIs, no network): the summary and overhead tables (netsim/analysis/verbs/report.py's builders), every figure of the
run, the message sequence chart and the deployment map of its first traced episode
(netsim/analysis/verbs/charts.py), the scenario, relative links to its Parquet files and a loading snippet.
"""

from __future__ import annotations

import base64
import html
import io
import os
from pathlib import Path

from netsim.analysis.verbs.charts import chart_figure, map_frames, output_file, read_trace, scenario_of, select, writing
from netsim.analysis.verbs.charts import chart_title as _chart_title
from netsim.core import results
from netsim.core.errors import UserError

PAGE = results.PAGE
PROGRESS: bool | None = None  # a tqdm bar over the page's parts: None, on a terminal only (tqdm's rule)
FIGURE_SUFFIXES = {".png": "image/png", ".svg": "image/svg+xml", ".gif": "image/gif", ".jpg": "image/jpeg"}


# ---- the page ----------------------------------------------------------------------------------
def _data_uri(data: bytes, mime: str) -> str:
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


def _figure_uri(fig, fmt: str = "svg") -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=110)
    return _data_uri(buf.getvalue(), FIGURE_SUFFIXES[f".{fmt}"])


def _html_table(rows: list[dict], columns) -> str:
    from netsim.analysis.tables import format_value

    cols = [(c, c) if isinstance(c, str) else (c[0], c[1]) for c in columns]
    head = "".join(f"<th>{html.escape(h)}</th>" for _, h in cols)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(format_value(r.get(k)))}</td>" for k, _ in cols) + "</tr>" for r in rows
    )
    # a wide table (the overhead table is about 300 characters) scrolls inside its own box, not the page
    return f'<div class="table-box"><table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>'


def run_figures(directory: Path, page: Path) -> list[Path]:
    """Every figure of the run: RUN/figures/** and the images at the run's top level (not the page)."""
    found = sorted(p for p in (directory / results.FIGURES_DIR).rglob("*") if p.suffix.lower() in FIGURE_SUFFIXES)
    found += sorted(p for p in directory.glob("*") if p.suffix.lower() in FIGURE_SUFFIXES and p != page)
    return [p for p in found if p.is_file()]


def _figure_block(title: str, uri: str, kind: str) -> str:
    return (
        f'<figure class="fig" data-kind="{kind}"><img src="{uri}" alt="{html.escape(title)}">'
        f"<figcaption>{html.escape(title)}</figcaption></figure>"
    )


def _trace_section(directory: Path) -> str:
    """The MSC and the map of the first traced episode, or why there are none."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from netsim.analysis.figures import deployment_map

    if not (directory / results.TRACE).exists():
        return (
            '<p class="note" id="no-trace">This run has no trace (run it with <code>--trace</code>): '
            "no message sequence chart and no deployment map.</p>"
        )
    table = read_trace(directory)
    first = int(min(table["frame"].to_pylist()))
    last = int(max(table["frame"].to_pylist()))
    sel = select(directory, table, frames=(first, min(first + 2, last + 1)))
    parts = [_figure_block(_chart_title(directory, sel), _figure_uri(chart_figure(directory, sel)), "msc")]
    hall = scenario_of(directory).deployment.factory_size_m
    frame = map_frames(directory, table, sel["protocol"], sel["lane"], [first])[0]
    fig = Figure(figsize=(6.4, 5.0), layout="constrained")
    FigureCanvasAgg(fig)
    deployment_map.draw_map(fig.add_subplot(), frame, hall_m=hall, protocol=sel["protocol"])
    title = f"deployment map: episode {sel['lane']}, frame {first}, sub-bands of {sel['protocol']}"
    parts.append(_figure_block(title, _figure_uri(fig), "map"))
    cmd = f"netsim trace {directory} --chart msc.svg --frames A:B --subnet 0,1 --protocol {sel['protocol']}"
    parts.append(
        f"<p>Other frames, subnetworks or protocols: <code>{html.escape(cmd)}</code>, "
        f"<code>netsim map {html.escape(str(directory))} --frame F</code>.</p>"
    )
    return "\n".join(parts)


def _trace_or_why(directory: Path) -> str:
    try:
        return _trace_section(directory)
    except UserError as exc:  # e.g. a trace without rows: the page says why instead of failing
        return f'<p class="note" id="no-trace">No chart: {html.escape(str(exc))}</p>'


_STYLE = """
body { font-family: sans-serif; margin: 1.5em; max-width: 1200px; }
.table-box { max-width: 100%; overflow-x: auto; margin-bottom: 1em; }
table { border-collapse: collapse; font-size: 0.8em; }
td, th { border: 1px solid #bbb; padding: 2px 6px; text-align: right; }
th { background: #eee; }
pre { background: #f6f6f6; padding: 0.6em; overflow-x: auto; font-size: 0.8em; }
figure.fig img { max-width: 100%; border: 1px solid #ddd; }
.note { color: #844; }
"""


def _parts(directory: Path, page: Path) -> tuple[dict[str, list[dict]], str, list[str], str]:
    """The page's tables (rows), scenario text, figure blocks and trace section, with a bar over them
    (:data:`PROGRESS`). UserError for a directory that is not a finished run."""
    from tqdm import tqdm

    from netsim.analysis.verbs.report import report_rows

    disable = None if PROGRESS is None else not PROGRESS
    with tqdm(total=3, desc=f"{page.name}: tables", unit="part", disable=disable, leave=False) as bar:
        rows = report_rows(directory)
        bar.update()
        try:
            scenario = (directory / results.SCENARIO_YAML).read_text()
        except (OSError, UnicodeDecodeError):
            raise UserError(f"{directory / results.SCENARIO_YAML}: missing or unreadable") from None
        bar.set_description(f"{page.name}: figures")
        figures = [
            _figure_block(
                str(p.relative_to(directory)), _data_uri(p.read_bytes(), FIGURE_SUFFIXES[p.suffix.lower()]), "run"
            )
            for p in run_figures(directory, page)
        ]
        bar.update()
        bar.set_description(f"{page.name}: chart and map")
        trace = _trace_or_why(directory)
        bar.update()
    return rows, scenario, figures, trace


def write_page(directory: Path, out: str | None = None) -> Path:
    """``netsim view RUN``: RUN/report.html (or ``out``), one file with everything inlined."""
    from netsim.analysis.tables import THIN_NOTE, headline_cells
    from netsim.analysis.verbs.report import HUMAN_COLUMNS
    from netsim.core import files

    if not directory.is_dir():
        raise UserError(f"{directory}: no such run directory")
    page = output_file(out or directory / PAGE, "--out", (".html", ".htm"))
    rows, scenario, figures, trace = _parts(directory, page)
    here = page.parent
    parquet = sorted(p for p in map(directory.joinpath, map(results.table_file, results.TABLES)) if p.is_file())
    links = "".join(
        f'<li><a href="{html.escape(Path(os.path.relpath(p, here)).as_posix())}">{html.escape(p.name)}</a></li>'
        for p in parquet
    )
    plants = (directory / results.PLANTS).as_posix()  # as the run was named on the command line
    snippet = (
        "import pyarrow.parquet as pq\nimport pyarrow.compute as pc\n\n"
        f'plants = pq.read_table("{plants}")  # protocol, episode, subnet, cost, ...\n'
        'cadic = plants.filter(pc.equal(plants["protocol"], "cadic"))\n'
        'print(pc.quantile(cadic["cost"], q=[0.5, 0.99, 0.999]))\n'
    )
    no_figs = (
        "" if figures else '<p class="note" id="no-figures">No figures in figures/ (netsim plot RUN draws them).</p>'
    )
    body = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>netsim run {html.escape(directory.name)}</title>
<link rel="icon" href="data:,"><style>{_STYLE}</style></head>
<body>
<h1>netsim run {html.escape(directory.name)}</h1>
<h2>Failed plants, control cost and packet error rates</h2>
{_html_table(headline_cells(rows["control"]), HUMAN_COLUMNS["control"])}
<p class="note">{html.escape(THIN_NOTE)}</p>
<h2>Execution overhead (counted from the message trace)</h2>
{_html_table(rows["overhead"], HUMAN_COLUMNS["overhead"])}
<h2>Figures</h2>
{no_figs}{"".join(figures)}
<h2>Message sequence chart and deployment map</h2>
{trace}
<h2>Scenario</h2>
<pre id="scenario">{html.escape(scenario)}</pre>
<h2>Data</h2>
<ul>{links}</ul>
<p>Loading them (pyarrow is installed with netsim):</p>
<pre id="snippet">{html.escape(snippet)}</pre>
</body></html>
"""
    with writing(page, "--out"):
        return files.atomic_write(page, body)
