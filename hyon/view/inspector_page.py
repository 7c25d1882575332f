"""The inspector's page (hyon.view.inspector): the diagram, the stage list and the
port values of the chosen stage, refreshed from ``snapshot.json`` ten times a
second. One self-contained HTML document: nothing is fetched from elsewhere."""

from __future__ import annotations

import html
import json

REFRESH_MS = 100

_STYLE = """
body { font: 14px system-ui, sans-serif; margin: 12px; color: #222; }
h1 { font-size: 17px; margin: 0 0 6px; }
#status { margin: 4px 0 8px; font-weight: 600; }
#status.fell, #status.over, #status.failed { color: #b00; }
#diagram { border: 1px solid #ddd; }
#diagram svg { width: 100%; height: auto; }  /* the whole controller in view */
#diagram g.node.stage { cursor: pointer; }
#diagram g.node.stage polygon { pointer-events: all; }
#diagram g.node.chosen polygon, #diagram g.node.chosen path { stroke: #d60; stroke-width: 3; }
#stages button { margin: 2px; }
#stages button.chosen { background: #fc8; }
table { border-collapse: collapse; margin-top: 6px; }
td, th { border: 1px solid #ccc; padding: 2px 6px; vertical-align: top; text-align: left; }
td.values { font-family: monospace; max-width: 70vw; word-break: break-all; }
"""

_SCRIPT = """
const NODES = JSON.parse(document.getElementById('nodes').textContent);
let chosen = null, snapshot = null;
function choose(path) {
  chosen = path;
  document.querySelectorAll('#stages button').forEach(
    b => b.classList.toggle('chosen', b.dataset.system === path));
  document.querySelectorAll('#diagram g.node').forEach(g => {
    const title = g.querySelector('title');
    g.classList.toggle('chosen', !!title && NODES[title.textContent] === path);
  });
  show();
}
function format(v) {
  return typeof v === 'number' ? Number(v.toPrecision(6)).toString() : String(v);
}
function rows(kind, ports) {
  return ports.map(p => {
    const values = 'value' in p ? p.value.map(format).join(' ') : p.text;
    return `<tr data-port="${kind}/${p.name}"><td>${kind === 'inputs' ? 'in' : 'out'}</td>` +
      `<td class="name">${p.name}</td><td class="size">${p.size}</td>` +
      `<td class="shape">${'shape' in p ? p.shape.join(' \u00d7 ') : ''}</td>` +
      `<td class="values">${values}</td></tr>`;
  }).join('');
}
function show() {
  const status = document.getElementById('status');
  if (snapshot) {
    status.className = snapshot.status;
    const stopped = ['over', 'fell', 'failed'].includes(snapshot.status);
    status.textContent = ('time' in snapshot ? `t = ${snapshot.time.toFixed(3)} s: ` : '') +
      snapshot.message + (stopped ? ' (the reset control in Meshcat runs it again)' : '');
  }
  const ports = document.getElementById('ports');
  const stage = snapshot && snapshot.systems && snapshot.systems[chosen];
  if (!chosen) { ports.innerHTML = '<p>Click a stage to see its port values.</p>'; return; }
  const title = `<h2 id="chosen">${chosen}</h2>`;
  if (!stage) { ports.innerHTML = `${title}<p>waiting for values</p>`; return; }
  ports.innerHTML = `${title}<table><tr><th></th><th>port</th>` +
    `<th>size</th><th>shape</th><th>values</th></tr>${rows('inputs', stage.inputs)}` +
    `${rows('outputs', stage.outputs)}</table>`;
}
async function refresh() {
  try {
    const query = chosen ? `?system=${encodeURIComponent(chosen)}` : '';
    const reply = await fetch(`snapshot.json${query}`, {cache: 'no-store'});
    snapshot = await reply.json();
    show();
  } catch (e) {
    document.getElementById('status').textContent = 'the run is not reachable';
  }
  setTimeout(refresh, REFRESH_MS);
}
document.querySelectorAll('#diagram g.node').forEach(g => {
  const title = g.querySelector('title');
  if (title && title.textContent in NODES) {
    g.classList.add('stage');
    g.addEventListener('click', () => choose(NODES[title.textContent]));
  }
});
document.querySelectorAll('#stages button').forEach(
  b => b.addEventListener('click', () => choose(b.dataset.system)));
show();
refresh();
"""


def page_html(svg: str | None, nodes: dict[str, str], listing: list[dict]) -> str:
    """The page: ``svg`` (the diagram, None where Graphviz is missing),
    ``nodes`` (the SVG's node titles -> system paths) and ``listing`` (each
    system's path and port names, the stage list)."""
    if svg is None:
        diagram = "<p>(Graphviz's dot is not installed: the stages and their ports)</p>"
    else:
        diagram = svg
    buttons = "".join(
        f'<li><button data-system="{html.escape(s["path"])}">{html.escape(s["path"])}'
        f'</button> in: {html.escape(", ".join(s["inputs"]) or "-")}; out: '
        f'{html.escape(", ".join(s["outputs"]) or "-")}</li>' for s in listing)
    nodes_json = json.dumps(nodes).replace("</", "<\\/")
    return (
        "<!DOCTYPE html><html><head><meta charset='utf-8'>"
        "<title>hyon: the controller, live</title>"
        f"<style>{_STYLE}</style></head><body>"
        "<h1>hyon: the controller, live</h1><div id='status'>waiting for the run</div>"
        f"<div id='diagram'>{diagram}</div><ul id='stages'>{buttons}</ul>"
        "<div id='ports'></div>"
        f"<script type='application/json' id='nodes'>{nodes_json}</script>"
        f"<script>const REFRESH_MS = {REFRESH_MS};{_SCRIPT}</script></body></html>")
