"""The intention graph as JSON (tables keyed by condition, thesis Snippet 4) and Graphviz dot
(thesis Fig. 16: enabled edges green, disabled ones red and dashed)."""

from __future__ import annotations

from typing import Any

from care_kb.inference.graph import Edge, IntentionGraph, condition_label


def graph_json(graph: IntentionGraph) -> dict[str, Any]:
    """``{nodes, tables: {enabled, disabled, always}, stats}``; table keys are conditions."""
    nodes = []
    for node, data in sorted(graph.g.nodes(data=True), key=lambda nd: _node_order(nd[0])):
        entry: dict[str, Any] = {"id": node, "kind": data.get("kind", "object")}
        if "action" in data:
            entry["for"] = str(data["action"])
        nodes.append(entry)
    return {"nodes": nodes, "tables": graph.tables(), "stats": graph.stats().as_dict()}


def _node_order(node: str) -> tuple[int, int, str]:
    if node.startswith("temp#"):
        return (1, int(node[5:]), "")
    return (0, 0, node)


def _escape(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"')


def _quote(text: str) -> str:
    return '"' + _escape(text) + '"'


def _style(graph: IntentionGraph, edge: Edge) -> str:
    if edge.cond is None:
        return "color=gray"
    if edge.geometric:
        return "color=darkgreen, style=dotted"
    return "color=darkgreen" if edge.enabled else "color=red, style=dashed"


def graph_dot(graph: IntentionGraph) -> str:
    """Graphviz source: objects as boxes, steps as points, edges labelled by condition."""
    lines = ["digraph intention {", "  rankdir=LR;", "  node [fontname=Helvetica];"]
    for node, data in sorted(graph.g.nodes(data=True), key=lambda nd: _node_order(nd[0])):
        if data.get("kind") == "step":
            lines.append(f"  {_quote(node)} [shape=point, width=0.08];")
        else:
            lines.append(f"  {_quote(node)} [shape=box, style=rounded];")
    for edge in sorted(graph.edges(), key=lambda e: e.key):
        label = '"' + _escape(condition_label(edge.cond)) + "\\n" + _escape(str(edge.action)) + '"'
        lines.append(f"  {_quote(edge.u)} -> {_quote(edge.v)} [label={label}, {_style(graph, edge)}];")
    lines.append("}")
    return "\n".join(lines) + "\n"
