"""The controller's stages live, beside Meshcat: a small page of hyon's.

Drake's Meshcat serves no pages of its own, so ``hyon run --meshcat`` also
starts an ``Inspector``: a tiny HTTP server on 127.0.0.1 (a free port) whose
page shows the controller's diagram (Graphviz's SVG of the stages) where
clicking a stage shows the values of its input and output ports.

The values are read on the simulation thread only: ``publish`` is called by
the live run's simulator monitor, reads the ports from the Context at most
every ``period`` of wall time and stores a JSON snapshot, which the HTTP
thread serves as it is. The HTTP thread never touches a Context: it only
notes which stages the page has asked for lately (``snapshot.json?system=``),
so that the monitor reads those alone.
"""

from __future__ import annotations

import json
import math
import reprlib
import shutil
import subprocess
import threading
import time
from collections.abc import Iterator, Sequence
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs

import numpy as np
from pydrake.systems.framework import (
    Context,
    Diagram,
    InputPortIndex,
    OutputPortIndex,
    PortDataType,
    System,
)

from hyon.view.inspector_page import page_html

CONTROLLER_NAME = "controller"  # a Diagram of the stages, where there is one
PUBLISH_PERIOD_S = 0.1  # wall time between snapshots
WANTED_FOR_S = 2.0  # wall time a stage is read for after the page asked for it
ABSTRACT_TEXT_CHARS = 300  # an abstract value is shown as the start of its repr


def walk(diagram: Diagram, prefix: str = "") -> Iterator[tuple[str, System]]:
    """Every system under ``diagram``, breadth first, with its path of names."""
    level = [(prefix, diagram)]
    while level:
        below = []
        for path, parent in level:
            for system in parent.GetSystems():
                name = f"{path}{system.get_name()}"
                yield name, system
                if isinstance(system, Diagram):
                    below.append((f"{name}/", system))
        level = below


def inspected_systems(root: Diagram, stage_names: Sequence[str]
                      ) -> tuple[Diagram | None, dict[str, System]]:
    """The controller Diagram (None where there is none) and the stages of
    ``stage_names`` (the run's stages of hyon.sim.catalogue) by path,
    wherever they sit in the tree (the first of each
    name, breadth first)."""
    found = dict(walk(root))
    controller = next((s for s in found.values()
                       if isinstance(s, Diagram) and s.get_name() == CONTROLLER_NAME), None)
    systems: dict[str, System] = {}
    for name in stage_names:
        match = next(((p, s) for p, s in found.items() if s.get_name() == name), None)
        if match is not None:
            systems[match[0]] = match[1]
    return controller, systems


def node_id(system: System) -> str:
    """The Graphviz node of a system drawn as one box, as Drake names it."""
    return system.GetGraphvizFragment(max_depth=0).fragments[0].split(" ", 1)[0]


def _inside(diagram: Diagram) -> set[int]:
    return {id(s) for _, s in walk(diagram)}


def stages_graphviz(root: Diagram, controller: Diagram | None,
                    systems: dict[str, System]) -> str:
    """Graphviz source of the controller Diagram (its subsystems drawn, as
    Drake draws it) and of each stage outside it (Drake's box), with the
    wires between them across the tree, and a grey box for each system
    outside that feeds them or reads them."""
    inner = _inside(controller) if controller is not None else set()
    drawn = ([controller] if controller is not None else []) + [
        s for s in systems.values() if id(s) not in inner]
    fragments = {id(s): s.GetGraphvizFragment(max_depth=1 if s is controller else 0)
                 for s in drawn}
    lines = ["digraph controller {", "rankdir=LR", "labelloc=t",
             f'label=<<B>the controller\'s stages</B> (of diagram {root.get_name()})>']
    for fragment in fragments.values():
        lines.extend(fragment.fragments)
    outside: dict[int, str] = {}

    def box(system: System) -> str:
        if id(system) not in outside:
            outside[id(system)] = f"x{len(outside)}"
            lines.append(f'{outside[id(system)]} [shape=box, style=rounded, color=grey, '
                         f'fontcolor=grey40, label="{system.get_name()}"];')
        return outside[id(system)]

    def sources(system: System, j: int) -> list[tuple[System, int]]:
        # An output of a Diagram not drawn: the subsystem's port it exports.
        if id(system) not in fragments and isinstance(system, Diagram):
            sub, k = system.get_output_port_locator(OutputPortIndex(j))
            return sources(sub, int(k))
        return [(system, j)]

    def sinks(system: System, i: int) -> list[tuple[System, int]]:
        if id(system) not in fragments and isinstance(system, Diagram):
            return [found for sub, k in system.GetInputPortLocators(InputPortIndex(i))
                    for found in sinks(sub, int(k))]
        return [(system, i)]

    wired = set()
    for _, diagram in [("", root), *walk(root)]:
        if not isinstance(diagram, Diagram) or id(diagram) in inner or id(diagram) in fragments:
            continue
        for (sink, i), (source, j) in diagram.connection_map().items():
            for out_of, jj in sources(source, int(j)):
                for into, ii in sinks(sink, int(i)):
                    to, fro = fragments.get(id(into)), fragments.get(id(out_of))
                    if to is None and fro is None:
                        continue
                    head = f"{to.input_ports[ii]}:w" if to else box(into)
                    tail = f"{fro.output_ports[jj]}:e" if fro else box(out_of)
                    if (tail, head) not in wired:
                        wired.add((tail, head))
                        lines.append(f"{tail} -> {head};")
    lines.append("}")
    return "\n".join(lines)


def render_svg(source: str) -> str | None:
    """The SVG that Graphviz's ``dot`` draws (None where dot is missing or fails)."""
    dot = shutil.which("dot")
    if dot is None:
        return None
    done = subprocess.run([dot, "-Tsvg"], input=source, text=True, capture_output=True,
                          check=False, timeout=60)
    if done.returncode != 0:
        return None
    svg = done.stdout
    return svg[svg.find("<svg"):]  # inline: no XML prolog or doctype


def _numbers(value: np.ndarray) -> list:
    """JSON numbers (non-finite ones as the strings "nan", "inf", "-inf")."""
    flat = np.asarray(value, dtype=float).ravel()
    if np.isfinite(flat).all():
        return flat.tolist()
    return [x if math.isfinite(x) else str(x) for x in flat.tolist()]


def port_value(port, context: Context) -> dict:
    """A port's name, size and value: numbers (an abstract value that is an
    array too, with its shape), or the start of an abstract value's text."""
    entry = {"name": port.get_name(), "size": port.size()}
    if hasattr(port, "HasValue") and not port.HasValue(context):
        entry["text"] = "(not connected)"
    elif port.get_data_type() == PortDataType.kVectorValued:
        entry["value"] = _numbers(port.Eval(context))
    else:
        value = port.EvalAbstract(context).get_value()
        if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
            entry.update(size=int(value.size), shape=list(value.shape),
                         value=_numbers(value))
        else:
            entry["text"] = reprlib.repr(value)[:ABSTRACT_TEXT_CHARS]
    return entry


class Inspector:
    """The page's HTTP server (started at once, on its own daemon thread) and
    the snapshot that the simulation thread publishes."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0,
                 period: float = PUBLISH_PERIOD_S):
        self.period = period
        self._lock = threading.Lock()
        self._page = page_html(None, {}, []).encode()
        self._snapshot = json.dumps({"status": "starting", "message": "starting"}).encode()
        self._systems: dict[str, System] = {}
        self.listing: list[dict] = []  # each inspected system's path and port names
        self._wanted: dict[str, float] = {}  # system path -> when the page last asked
        self._last_publish = -math.inf
        self.publications = 0
        inspector = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self) -> None:  # noqa: N802 (the standard library's name)
                path, _, query = self.path.partition("?")
                if path in ("/", "/index.html"):
                    inspector._send(self, inspector._page, "text/html; charset=utf-8")
                elif path == "/snapshot.json":
                    wanted = parse_qs(query).get("system", [])
                    with inspector._lock:
                        now = time.monotonic()
                        inspector._wanted.update({s: now for s in wanted
                                                  if s in inspector._systems})
                        body = inspector._snapshot
                    inspector._send(self, body, "application/json")
                else:
                    self.send_error(404)

            def log_message(self, *args) -> None:  # no line per request
                pass

        self._server = ThreadingHTTPServer((host, port), Handler)
        self._server.daemon_threads = True
        self._thread = threading.Thread(target=self._server.serve_forever,
                                        name="hyon-inspector", daemon=True)
        self._thread.start()

    @staticmethod
    def _send(handler: BaseHTTPRequestHandler, body: bytes, content_type: str) -> None:
        handler.send_response(200)
        handler.send_header("Content-Type", content_type)
        handler.send_header("Content-Length", str(len(body)))
        handler.send_header("Cache-Control", "no-store")
        handler.end_headers()
        handler.wfile.write(body)

    @property
    def url(self) -> str:
        host, port = self._server.server_address[:2]
        return f"http://{host}:{port}/"

    def attach(self, root: Diagram, stage_names: Sequence[str]) -> None:
        """Draws the controller of ``root`` and chooses the stages to read."""
        controller, systems = inspected_systems(root, stage_names)
        svg = render_svg(stages_graphviz(root, controller, systems))
        nodes = {node_id(s): path for path, s in systems.items()} if svg else {}
        listing = [{"path": path,
                    "inputs": [s.get_input_port(i).get_name()
                               for i in range(s.num_input_ports())],
                    "outputs": [s.get_output_port(i).get_name()
                                for i in range(s.num_output_ports())]}
                   for path, s in systems.items()]
        with self._lock:
            self._systems = systems
            self._page = page_html(svg, nodes, listing).encode()
        self.listing = listing
        self._last_publish = -math.inf

    @property
    def snapshot(self) -> bytes:
        """The latest JSON snapshot, as served."""
        with self._lock:
            return self._snapshot

    def forget_requests(self) -> None:
        """As if the page had asked for no stage yet."""
        with self._lock:
            self._wanted.clear()

    def publish(self, root_context: Context, status: str, message: str,
                force: bool = False) -> bool:
        """Reads the ports of the stages the page asked for lately (on the
        simulation thread), at most every ``period`` of wall time unless
        ``force``; returns whether it did."""
        now = time.monotonic()
        if not force and now - self._last_publish < self.period:
            return False
        self._last_publish = now
        with self._lock:
            wanted = [p for p, asked in self._wanted.items() if now - asked < WANTED_FOR_S]
        systems = {}
        for path in wanted:
            system = self._systems[path]
            context = system.GetMyContextFromRoot(root_context)
            systems[path] = {
                "inputs": [port_value(system.get_input_port(i), context)
                           for i in range(system.num_input_ports())],
                "outputs": [port_value(system.get_output_port(i), context)
                            for i in range(system.num_output_ports())],
            }
        self.publications += 1
        body = json.dumps({"time": root_context.get_time(), "status": status,
                           "message": message, "publication": self.publications,
                           "systems": systems}).encode()
        with self._lock:
            self._snapshot = body
        return True

    def close(self) -> None:
        self._server.shutdown()
        self._server.server_close()
