"""The Model tab's diagnosis: verdict, ranked candidates with held-out error-reduction bars, Add.

Each candidate shows how much of the held-out error it removes (a bar), whether that is
significant (and its p value), the evidence sentence in the data's own numbers, and the
look-alikes that predict as well with the experiment that tells them apart. Its Add button
hands the effect to the workbench (console/model_tab.py), which fits it and grows the ladder.
"""

from __future__ import annotations

import html
from typing import Callable

import numpy as np
import viser

SHOWN = 6   # candidates listed; the rest are in the daemon's document
USER_TERMS = ("term:", "sensor:")   # a user term: a force (or a reading) with its formula


def label_of(candidate: dict) -> str:
    axis = candidate.get("axis")
    return candidate["effect"] if not axis else f"{candidate['effect']}:{axis}"


def _number(value, digits: str = ".2g") -> str:
    return format(value, digits) if isinstance(value, (int, float)) else "n/a"


def candidate_html(rank: int, candidate: dict) -> str:
    """One candidate as a block: name, reduction bar, significance, evidence, look-alikes."""
    reduction = float(candidate.get("error_reduction") or 0.0)
    width = max(0.0, min(1.0, reduction)) * 100
    significant = bool(candidate.get("significant"))
    color = "#2a8a3a" if significant else "#999"
    mark = "significant" if significant else "not significant"
    lookalikes = candidate.get("lookalikes") or []
    tell = candidate.get("tell_apart") or []
    alike = (f'<div style="font-size:0.8em">looks like {html.escape(", ".join(lookalikes))}: '
             f'<i>{html.escape(tell[0] if tell else "")}</i></div>') if lookalikes else ""
    return (
        f'<div class="candidate" data-rank="{rank}" data-label="{html.escape(label_of(candidate))}"'
        f' style="border-top:1px solid #ddd;padding:4px 0">'
        f'<div><b>{rank}. {html.escape(label_of(candidate))}</b> '
        f'<span class="reduction">{100 * reduction:.1f} %</span> of the held-out error</div>'
        f'<div style="background:#eee;height:10px;border-radius:3px">'
        f'<div style="background:{color};width:{width:.1f}%;height:10px;border-radius:3px">'
        f'</div></div>'
        f'<div style="font-size:0.8em;color:{color}">{mark} (p = '
        f'{_number(candidate.get("p_value"))}, folds '
        f'{", ".join(f"{100 * r:.0f} %" for r in candidate.get("fold_reductions") or [])})</div>'
        f'<div style="font-size:0.8em">{html.escape(candidate.get("evidence") or "")}</div>'
        f'{alike}</div>')


def unexplained_html(missing: dict) -> str:
    """The unexplained part: where it lives, what it follows, its signature and the proposed
    term with what it removes held out."""
    proposal = missing.get("proposal") or {}
    follows = ", ".join(missing.get("depends_on") or []) or "no single variable"
    term = (f'<div>proposed: <code class="proposal">{html.escape(str(proposal["term"]))}'
            f'</code> removes {100 * float(proposal.get("error_reduction") or 0):.0f} % of the '
            f'held-out error</div>') if proposal.get("term") else \
        "<div>no term of the library pays its way on held-out windows</div>"
    return (f'<div class="unexplained" style="border-top:2px solid #c0392b;padding:4px 0">'
            f'<div><b>Not in the vocabulary</b>: in {html.escape(str(missing.get("channel")))}'
            f', following {html.escape(follows)}</div>'
            f'<div style="font-size:0.8em">{html.escape(str(missing.get("signature") or ""))}'
            f'</div>{term}</div>')


class DiagnoseView:
    """Verdict and candidates of the last diagnose; `on_add(label)` when Add is clicked."""

    def __init__(self, gui, on_add: Callable[[str], None], run_button) -> None:
        self.gui, self.on_add = gui, on_add
        self.verdict = gui.add_markdown("Diagnose names the effect the model misses, ranked by "
                                        "how much of the held-out error it removes.")
        self.separating = run_button
        self.separating.visible = False
        self.residual = gui.add_uplot(
            (np.zeros(1), np.zeros(1)),
            ({"label": "state"}, {"label": "mean residual", "stroke": "#c0392b", "width": 2,
                                  "points": {"show": True, "size": 6}}),
            title="Residual against the state (top candidate)", height=150,
            scales={"x": {"time": False, "auto": True}}, legend={"show": True})
        self.list = gui.add_folder("Candidates")
        self._handles: list = []
        self.experiment: dict | None = None

    def show(self, doc: dict, in_model: list[str]) -> None:
        for handle in self._handles:
            handle.remove()
        self._handles = []
        self.verdict.content = f"**Verdict:** {doc.get('verdict', '')}"
        candidates = doc.get("candidates") or []
        with self.list:
            for rank, candidate in enumerate(candidates[:SHOWN], start=1):
                self._handles.append(self.gui.add_html(candidate_html(rank, candidate)))
                label = label_of(candidate)
                button = self.gui.add_button(f"Add {label}", icon=viser.Icon.PLUS,
                                             color="green" if candidate.get("significant")
                                             else None, disabled=label in in_model)
                button.on_click(lambda event, label=label: self.on_add(label))
                self._handles.append(button)
            if not candidates:
                self._handles.append(self.gui.add_markdown("No candidate left to try."))
            self._show_unexplained(doc.get("unexplained"), in_model)
        self.experiment = separating_experiment(candidates)
        self.separating.visible = self.experiment is not None
        self._show_residual(doc, candidates[0] if candidates else None)

    def _show_unexplained(self, missing: dict | None, in_model: list[str]) -> None:
        """What no effect of the vocabulary explains, and the term proposed for it with an
        Add button of its own (the term as `--model` takes it)."""
        if not missing:
            return
        self._handles.append(self.gui.add_html(unexplained_html(missing)))
        term = (missing.get("proposal") or {}).get("term")
        if isinstance(term, str) and term.startswith(USER_TERMS):
            button = self.gui.add_button("Add the proposed term", icon=viser.Icon.PLUS,
                                         color="green", disabled=term in in_model)
            button.on_click(lambda event: self.on_add(term))
            self._handles.append(button)

    def _show_residual(self, doc: dict, top: dict | None) -> None:
        """The equation residual binned against the state the top candidate acts on: a
        constant for a tilt, a curve rising toward zero speed for Stribeck friction…"""
        shapes = (doc.get("residuals") or {}).get("against_states") or {}
        key = residual_key(top) if top else None
        shape = shapes.get(key) if key else None
        if not shape or len(shape.get("at") or []) < 2:
            return
        self.residual.data = (np.asarray(shape["at"], float), np.asarray(shape["mean"], float))
        self.residual.title = f"Residual against the state: {key.replace('~', ' against ')}"

    def clear(self) -> None:
        for handle in self._handles:
            handle.remove()
        self._handles = []
        self.verdict.content = ""
        self.separating.visible = False
        self.experiment = None


def separating_experiment(candidates: list[dict]) -> dict | None:
    """The identification run that tells the top significant candidate from its first
    look-alike: the diagnosis' own proposal ("separating_experiment", one identify request per
    look-alike: the excitation that separates the pair), else a run of the drive the effect
    acts on."""
    top = next((c for c in candidates if c.get("significant")), None)
    if top is None or not top.get("lookalikes"):
        return None
    proposals = top.get("separating_experiment")
    if isinstance(proposals, list) and proposals and isinstance(proposals[0], dict):
        return proposals[0]
    axis = top.get("axis")
    return {"axes": [axis if axis in ("x", "gamma") else "x"]}


def describe_experiment(run: dict, body: dict) -> str:
    """'speed_sweep of x, 25 s, at 0.76 of its size': the run the daemon started for `body`
    (its excitation as designed for the swing limit, when it says)."""
    design = run.get("excitation") or {}
    shape = design.get("shape") or (body.get("excitation") or {}).get("shape", "paper")
    text = f"{shape} of {', '.join(body.get('axes') or ['x'])}"
    if isinstance(run.get("duration_s"), (int, float)):
        text += f", {run['duration_s']:.0f} s"
    scale = design.get("scale")
    if isinstance(scale, (int, float)) and scale < 1.0:
        text += f", at {scale:.2f} of its size for the swing limit"
    return text


def residual_key(candidate: dict) -> str:
    """Which of the diagnosis' residual-against-state shapes shows a candidate's signature:
    a drive's residual force against its speed (against its position for position-dependent
    friction), a swing's residual acceleration against its rate for damping and drag, else
    against its angle."""
    effect, axis = candidate["effect"], candidate.get("axis") or "phi"
    if axis in ("x", "gamma"):
        quantity = "x_force_v" if axis == "x" else "gamma_torque_v"
        state = axis if effect == "position_dependent_friction" else f"{axis}_dot"
    else:
        quantity = f"{axis}_acc"
        state = f"{axis}_dot" if effect in ("swing_damping", "swing_drag") else axis
    return f"{quantity}~{state}"
