"""The console's Model tab: compare the model with a recording, diagnose it, add what is missing.

A client of the daemon's workbench API (console/model_client.py) only: the recording is one the
daemon stores (the run that just ended is selected) or one imported from the user's disk; the
model is the effects ticked plus free-text terms; every computation is a daemon job followed
with a progress bar and cancellable (console/jobs.py). Compare draws the fit and feeds the 3D
replay's ghost (console/replay_panel.py); Diagnose ranks candidates (console/diagnose_view.py);
Add fits one and grows the error ladder (console/ladder.py); what was learnt is saved as a crane
file and applied to the crane.
"""

from __future__ import annotations

import re
import threading
from typing import Any, Callable

import viser

from antiswing.console.diagnose_view import USER_TERMS, DiagnoseView, describe_experiment
from antiswing.console.jobs import Tasks
from antiswing.console.ladder import LadderView, Step, params_lines
from antiswing.console.model_client import ModelApi
from antiswing.console.model_plots import CompareCharts, fit_numbers_html
from antiswing.console.replay_panel import ReplayPanel
from antiswing.errors import AntiswingError, ConflictError, InputError

NONE = "(none)"
DEFAULT_HORIZON_S = 1.0


def effect_labels(effects: list[dict]) -> list[str]:
    """Every NAME:AXIS (or NAME, for an effect without axes) of the vocabulary."""
    labels = []
    for effect in effects:
        axes = effect.get("axes") or []
        labels += [f"{effect['effect']}:{axis}" for axis in axes] if axes else [effect["effect"]]
    return labels


_SETTING = re.compile(r"^[A-Za-z_]\w*\s*=")   # `a=0.3[0,2]`: a user term's setting


def split_terms(text: str) -> list[str]:
    """The free-text entries (`term:…`/`sensor:…` formulas or NAME[:AXIS]), separated by
    semicolons or new lines (a formula may hold commas); a piece that is a setting
    (`NAME=START[LOW,HIGH]`) stays with the term before it, as `--model` reads it."""
    entries: list[str] = []
    for piece in (p.strip() for p in re.split(r"[;\n]", text or "")):
        if piece and entries and _SETTING.match(piece) and entries[-1].startswith(USER_TERMS):
            entries[-1] += f"; {piece}"
        elif piece:
            entries.append(piece)
    return entries


class ModelTab:
    def __init__(self, gui, console, do: Callable) -> None:
        self.gui, self.console, self._do_action = gui, console, do
        self.api = ModelApi(console.client)
        self.tasks = Tasks(self.api, self._progress, self._error)
        self.model: list[str] = []          # the effects in force, in the order added
        self.prediction: dict | None = None
        self.crane_name: str | None = None
        self._checkboxes: dict[str, Any] = {}
        self._effects_guard = threading.Lock()
        self._diagnose_run: int | None = None
        self._recording_section(gui)
        self._model_section(gui)
        self._action_section(gui)
        with gui.add_folder("Compare"):
            self.fit_numbers = gui.add_html(fit_numbers_html({}))
            self.charts = CompareCharts(gui)
        with gui.add_folder("3D replay"):
            self.replay = ReplayPanel(gui, console.server.scene, console.scene,
                                      self._do, self._replay_data)
        with gui.add_folder("Diagnose"):
            run = gui.add_button("Run the separating experiment", icon=viser.Icon.FLASK)
            run.on_click(lambda event: self._do(event, self.run_separating_experiment,
                                                "Separating experiment started"))
            self.diagnosis = DiagnoseView(gui, self.add_effect, run)
        with gui.add_folder("Error ladder"):
            self.ladder = LadderView(gui)
            self._button("Undo", self.undo, "Last step undone", icon=viser.Icon.ARROW_BACK_UP)
        self._crane_section(gui)

    # --- building --------------------------------------------------------------------------
    def _button(self, label: str, action: Callable[[], Any], done: str, **style):
        button = self.gui.add_button(label, **style)
        button.on_click(lambda event: self._do(event, action, done))
        return button

    def _do(self, event, action: Callable[[], Any], done: str) -> None:
        self._do_action(event, action, done, self.message)

    def _recording_section(self, gui) -> None:
        self.recording = gui.add_dropdown("Recording to model", (NONE,), initial_value=NONE)
        self._button("Refresh", self.refresh, "Lists refreshed", icon=viser.Icon.REFRESH)
        self.sidecar_upload = gui.add_upload_button(
            "Sidecar JSON (optional, first)", icon=viser.Icon.FILE_SETTINGS,
            mime_type="application/json", hint="the recording's .json sidecar, before its CSV")
        self.csv_upload = gui.add_upload_button("Import CSV from disk", icon=viser.Icon.UPLOAD,
                                                mime_type="text/csv")
        self.import_message = gui.add_markdown("")
        self._sidecar: tuple[str, bytes] | None = None
        self.sidecar_upload.on_upload(self._sidecar_uploaded)
        self.csv_upload.on_upload(lambda event: self._do(
            event, lambda: self.import_csv(self.csv_upload.value.name,
                                           self.csv_upload.value.content), "Recording imported"))

    def _model_section(self, gui) -> None:
        self.model_folder = gui.add_folder("Model: effects in force", expand_by_default=False)
        with self.model_folder:
            self.model_note = gui.add_markdown("Effects load from the daemon…")
        self.terms = gui.add_text("Extra terms (; between)", "",
                                  hint="user terms `term:…` or NAME:AXIS, separated by ;")
        self.horizon = gui.add_number("Horizon [s]", DEFAULT_HORIZON_S, min=0.05, max=30.0,
                                      step=0.05)

    def _action_section(self, gui) -> None:
        self._button("Compare", self.compare, "Compare started", color="blue",
                     icon=viser.Icon.CHART_LINE)
        self._button("Diagnose", self.diagnose, "Diagnose started", color="violet",
                     icon=viser.Icon.STETHOSCOPE)
        self._button("Cancel", self.cancel, "Cancelled", icon=viser.Icon.X)
        self.progress = gui.add_progress_bar(0.0, animated=False)
        self.progress_text = gui.add_markdown("Idle.")
        self.message = gui.add_markdown("")

    def _crane_section(self, gui) -> None:
        with gui.add_folder("Use what was learnt"):
            self.crane_field = gui.add_text("Crane file name", "identified-crane")
            self._button("Save as crane file", self.save_crane, "Crane file saved",
                         icon=viser.Icon.DEVICE_FLOPPY)
            download = gui.add_button("Download crane file", icon=viser.Icon.DOWNLOAD)
            download.on_click(lambda event: self._do(event, lambda: self.download(event),
                                                     "Crane file sent"))
            self._button("Apply to the crane", self.apply_crane, "Crane file applied",
                         color="orange", icon=viser.Icon.CHECK)
            self.crane_message = gui.add_markdown("")

    # --- importing from disk ---------------------------------------------------------------
    def _sidecar_uploaded(self, event) -> None:
        upload = self.sidecar_upload.value
        self._sidecar = (upload.name, upload.content)
        self.import_message.content = f"Sidecar **{upload.name}** ready: now import its CSV."

    def import_csv(self, file_name: str, content: bytes) -> dict:
        """Send a CSV (and the sidecar uploaded before it) to the daemon, which validates it
        as it reads its own recordings; a refusal is shown in its words, nothing is stored."""
        sidecar, self._sidecar = self._sidecar, None
        try:
            answer = self.api.import_recording(file_name, content,
                                               sidecar[1] if sidecar else None)
        except AntiswingError as exc:
            self.import_message.content = f"⚠ **{file_name} refused**: {exc}"
            raise
        self.import_message.content = (f"✓ imported **{answer['name']}**: {answer.get('rows')} "
                                       f"rows, {answer.get('seconds', 0):.1f} s")
        self.refresh(select=answer["name"])
        return answer

    # --- lists -----------------------------------------------------------------------------
    def refresh(self, select: str | None = None) -> list[str]:
        names = self.api.recordings()
        options = tuple(names) or (NONE,)
        current = self.recording.value
        if options != tuple(self.recording.options):
            self.recording.options = options
        chosen = select if select in names else current if current in names else options[-1]
        self.recording.value = chosen
        with self._effects_guard:     # the loop's first lists and a click may both get here
            if not self._checkboxes:
                self._load_effects()
        return names

    def _load_effects(self) -> None:
        labels = effect_labels(self.api.effects())
        with self.model_folder:
            for label in labels:
                box = self.gui.add_checkbox(label, label in self.model)
                box.on_update(lambda event, label=label: self._ticked(event, label))
                self._checkboxes[label] = box
        self.model_note.content = "Tick the effects the model should contain (fitted)."

    def _ticked(self, event, label: str) -> None:
        if event.client is None:        # set from here (Add, Undo), already in self.model
            return
        if event.target.value and label not in self.model:
            self.model.append(label)
        elif not event.target.value and label in self.model:
            self.model.remove(label)

    def _set_model(self, model: list[str]) -> None:
        self.model = list(model)
        for label, box in self._checkboxes.items():
            box.value = label in self.model

    def run_ended(self, run: dict) -> None:
        """A run ended with a recording: select it; diagnose it if it was our experiment."""
        try:
            self.refresh(select=run["recording"])
        except AntiswingError as exc:
            self.message.content = f"⚠ {exc}"
            return
        if run.get("id") == self._diagnose_run:
            self._diagnose_run = None
            self.diagnose()

    # --- what the job runs on --------------------------------------------------------------
    def _selected(self) -> str:
        name = self.recording.value
        if not name or name == NONE:
            raise InputError("recording: none selected (Refresh, or import one)")
        return name

    def full_model(self) -> list[str]:
        return self.model + [t for t in split_terms(self.terms.value) if t not in self.model]

    def _progress(self, fraction: float, text: str) -> None:
        self.progress.value = round(100.0 * fraction, 1)
        self.progress_text.content = text

    def _error(self, text: str) -> None:
        self.message.content = f"⚠ {text}"
        self.progress_text.content = "Failed."

    # --- the actions -----------------------------------------------------------------------
    def compare(self) -> None:
        recording, model, horizon = self._selected(), self.full_model(), self.horizon.value

        def task(tasks: Tasks) -> None:
            generation = tasks.generation
            doc = tasks.job(recording, "predict", model, horizon)
            if tasks.current(generation):
                top = self.ladder.top
                if top is None or top.model != model:
                    self.ladder.reset(Step(model, None, doc))
                self._show_prediction(doc)
        self.tasks.start("compare", task)

    def diagnose(self) -> None:
        recording, model, horizon = self._selected(), self.full_model(), self.horizon.value

        def task(tasks: Tasks) -> None:
            generation = tasks.generation
            doc = tasks.job(recording, "diagnose", model, horizon)
            if tasks.current(generation):
                self.diagnosis.show(doc, model)
                self.message.content = f"Diagnosed {recording} with model " \
                                       f"{', '.join(model) or 'base'}."
        self.tasks.start("diagnose", task)

    def add_effect(self, label: str) -> None:
        """Add: the effect (or the diagnosis' proposed term) joins the model, is fitted, and
        the ladder grows a step. A term goes into the terms field, where the model keeps it."""
        if label.startswith(USER_TERMS) and label not in split_terms(self.terms.value):
            self.terms.value = "\n".join(split_terms(self.terms.value) + [label])
        try:
            recording, horizon = self._selected(), self.horizon.value
            model = self.full_model() + ([] if label in self.full_model() else [label])

            def task(tasks: Tasks) -> None:
                generation = tasks.generation
                fit = tasks.job(recording, "fit", model, horizon)
                prediction = tasks.job(recording, "predict", model, horizon)
                if tasks.current(generation):
                    if self.ladder.top is None:
                        self.ladder.reset(Step([], None, None))
                    self.ladder.push(Step(model, fit, prediction))
                    self._set_model([m for m in model if m in self._checkboxes] or model)
                    self._show_prediction(prediction)
                    self.message.content = f"✓ {label} added and fitted."
            self.tasks.start("add", task)
        except AntiswingError as exc:
            self.message.content = f"⚠ {exc}"

    def undo(self) -> None:
        if self.tasks.busy:
            raise ConflictError("undo: a workbench task is running; wait or Cancel it")
        step = self.ladder.pop()
        if step is None:
            raise InputError("undo: no added effect to take back")
        self._set_model(step.model)
        if step.prediction is not None:
            self._show_prediction(step.prediction)
        else:
            self.message.content = "The plots still show the model before Undo: Compare " \
                                   "redraws them."

    def cancel(self) -> None:
        said = self.tasks.cancel()
        self.progress.value = 0.0
        self.progress_text.content = f"Cancelled: {said}."

    def _show_prediction(self, doc: dict) -> None:
        self.prediction = doc
        free = (doc.get("free_run") or {}).get("fit_percent")
        self.fit_numbers.content = fit_numbers_html(doc.get("fit_percent") or {}, free)
        self.charts.show(doc)
        self.replay.model_changed()

    def _replay_data(self) -> tuple[dict | None, float]:
        """The prediction the ghost shows, and the crane's cable length."""
        status = self.console.status or {}
        return self.prediction, (status.get("crane") or {}).get("cable_length_m", 0.9)

    # --- using the result ------------------------------------------------------------------
    def save_crane(self) -> None:
        recording, model, horizon = self._selected(), self.full_model(), self.horizon.value
        name = self.crane_field.value.strip()

        def task(tasks: Tasks) -> None:
            self._progress(0.0, f"save: fitting {', '.join(model) or 'base'} for {name}")
            answer = self.api.save_crane(name, recording, model, horizon)
            self.crane_name = answer.get("name", name)
            self._progress(1.0, "save: done")
            self.crane_message.content = (
                f"✓ saved **{self.crane_name}**: the recording's parameters with "
                f"{', '.join(model)} fitted; Download or Apply it.  \n"
                + params_lines(answer.get("fitted") or {}))
        self.tasks.start("save", task)

    def _saved(self) -> str:
        if not self.crane_name:
            raise InputError("crane file: none saved yet (Save as crane file first)")
        return self.crane_name

    def download(self, event) -> None:
        text = self.api.crane_file(self._saved())
        if event.client is not None:
            event.client.send_file_download(f"{self.crane_name}.json", text.encode("utf-8"))

    def apply_crane(self) -> None:
        answer = self.api.apply_crane(self._saved())
        effects = ", ".join((answer.get("config") or {}).get("effects") or {}) or "none"
        self.crane_message.content = (f"✓ **{answer.get('applied', self.crane_name)}** applied "
                                      f"to the crane; effects in force: {effects}; the "
                                      f"controller was designed for it.")

    def run_separating_experiment(self) -> None:
        """Start the identification run that tells the look-alikes apart; its recording is
        diagnosed when the run ends."""
        body = self.diagnosis.experiment
        if body is None:
            raise InputError("separating experiment: no look-alikes to tell apart")
        run = self.console.client.identify(**body)
        self._diagnose_run = run.get("id")
        self.message.content = (f"Separating experiment running ({describe_experiment(run, body)});"
                                f" its recording is diagnosed when it ends.")

    def frame(self, now: float) -> bool:
        """Called by the console's loop: True while the replay owns the 3D view."""
        return self.replay.frame(now)

    def close(self) -> None:
        self.tasks.cancel()
        self.api.close()
