"""Which findings of chapter 3 depend on which analysis choice: ``table_ch3_sensitivity``.

Every finding of :data:`stgmm_lib.stroke.verdicts.FINDINGS` is evaluated under the thesis's reading
(:data:`~stgmm_lib.stroke.analysis.THESIS_ANALYSIS`) and under each alternative of :func:`analysis_choices`, which
changes one choice at a time: MAS numeric instead of a factor, uncentred covariates (and both: the plain lmerTest
reading of MAS scores), the pooled group x target
models for comparisons within a group, Kenward-Roger instead of Satterthwaite df, all models without Subject 5,
and three variants of the ordinal model. A cell reads ``yes`` / ``no`` (the data show the finding or not) with the
numbers behind it, ``=`` when the choice leaves the finding's verdict and numbers as under the thesis's reading,
and ``n/a`` when the finding cannot be evaluated; ``†`` marks a verdict resting on a singular fit, ``‡`` one whose
ordinal fit is (near-)separated or not estimable.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import pandas as pd

from stgmm_lib.notebook import progress_bar
from stgmm_lib.stroke.analysis import THESIS_ANALYSIS, AnalysisChoice, Ch3Models, fit_ch3_models, fit_ordinal_variants
from stgmm_lib.stroke.verdicts import FINDINGS, evaluate_findings

__all__ = ["analysis_choices", "Sensitivity", "run_sensitivity", "FLAG_MARKS"]

FLAG_MARKS = {"singular": "†", "separation": "‡", "not estimable": "‡"}
"""Marks appended to a cell for the flags of its verdict."""


def analysis_choices(exclude_subject: str | None = "S05") -> list[AnalysisChoice]:
    """The thesis's reading and the alternatives, one choice changed at a time.

    Parameters
    ----------
    exclude_subject : str or None
        The subject of the thesis's exclusion refit (Subject 5); None leaves out that alternative.

    Returns
    -------
    list of AnalysisChoice
        The thesis's reading first.
    """
    base = THESIS_ANALYSIS.replace(refit_without=exclude_subject)
    choices = [
        base,
        base.replace(label="MAS numeric", mas="numeric"),
        base.replace(label="uncentred covariates", centre=False),
        base.replace(label="MAS numeric, uncentred", mas="numeric", centre=False),
        base.replace(label="pooled group x target models", within="pooled"),
        base.replace(label="Kenward-Roger df", ddf="kenward-roger"),
    ]
    if exclude_subject is not None:
        choices.append(base.replace(label=f"without {exclude_subject}", exclude=(exclude_subject,),
                                    refit_without=None))
    choices += [
        base.replace(label="ordinal: cluster-robust SE", ordinal="rows, cluster-robust"),
        base.replace(label="ordinal: one row per subject", ordinal="per subject"),
        base.replace(label="ordinal: random intercept", ordinal="random intercept"),
    ]
    return choices


@dataclass
class Sensitivity:
    """Verdicts of every finding under every analysis choice.

    Attributes
    ----------
    verdicts : pandas.DataFrame
        Long table: ``choice, key, section, thesis, shown, regenerated, flags``.
    models : dict
        Choice label -> :class:`~stgmm_lib.stroke.analysis.Ch3Models`.
    choices : list of AnalysisChoice
    """

    verdicts: pd.DataFrame
    models: dict
    choices: list

    @property
    def reference(self) -> str:
        """Label of the thesis's reading (the first choice)."""
        return self.choices[0].label

    def table(self, *, compact: bool = False) -> pd.DataFrame:
        """``table_ch3_sensitivity``: one row per finding, one column per choice.

        Parameters
        ----------
        compact : bool
            Cells with the verdict and its marks only, without the numbers.

        Returns
        -------
        pandas.DataFrame
            Index: finding key; ``section, thesis``, one cell per choice (see the module docstring) and
            ``changes under`` (the choices whose verdict differs from the thesis's reading, with their verdict).
        """
        ref = self.verdicts[self.verdicts["choice"] == self.reference].set_index("key")
        out = ref[["section", "thesis"]].copy()
        for choice in self.choices:
            sub = self.verdicts[self.verdicts["choice"] == choice.label].set_index("key").reindex(ref.index)
            cells = []
            for key, r in zip(ref.index, sub.itertuples(), strict=True):
                same = r.shown == ref.at[key, "shown"] and r.regenerated == ref.at[key, "regenerated"]
                cells.append("=" if same and choice.label != self.reference else _cell(r, compact))
            out[choice.label] = cells
        out["changes under"] = [self._changes_text(key) for key in out.index]
        return out

    def changes(self, key: str) -> dict[str, bool | None]:
        """Choices under which a finding's verdict differs from the thesis's reading -> their verdict."""
        v = self.verdicts[self.verdicts["key"] == key].set_index("choice")["shown"]
        ref = v[self.reference]
        return {c.label: v[c.label] for c in self.choices[1:] if v[c.label] != ref}

    def _changes_text(self, key: str) -> str:
        return ", ".join(f"{label} ({_word(shown)})" for label, shown in self.changes(key).items()) or "none"

    def survival(self) -> pd.DataFrame:
        """One row per finding: its verdict under the thesis's reading and the choices that change it."""
        ref = self.verdicts[self.verdicts["choice"] == self.reference].set_index("key")
        return pd.DataFrame({
            "section": ref["section"], "thesis": ref["thesis"],
            "thesis reading": [_cell(r, True) for r in ref.itertuples()],
            "changes under": [self._changes_text(k) for k in ref.index],
        })

    def summary_lines(self) -> list[str]:
        """One sentence per alternative choice: how many verdicts it changes, and which."""
        lines = []
        n = self.verdicts["key"].nunique()
        for choice in self.choices[1:]:
            changed = [k for k in self.verdicts["key"].unique() if choice.label in self.changes(k)]
            which = f": {', '.join(changed)}" if changed else ""
            lines.append(f"{choice.label}: changes {len(changed)} of {n} verdicts{which}")
        return lines


def _word(shown) -> str:
    return "n/a" if shown is None else ("yes" if shown else "no")


def _cell(row, compact: bool = False) -> str:
    marks = "".join(sorted({FLAG_MARKS[f.strip()] for f in str(row.flags).split(",") if f.strip() in FLAG_MARKS}))
    return f"{_word(row.shown)}{marks}" if compact else f"{_word(row.shown)}{marks}: {row.regenerated}"


def _models(table: pd.DataFrame, choice: AnalysisChoice, fitted: dict[AnalysisChoice, Ch3Models]) -> Ch3Models:
    """Fit a choice's models, reusing the mixed models of a choice that differs only in the ordinal variant."""
    for done, models in fitted.items():
        if dataclasses.replace(done, label=choice.label, ordinal=choice.ordinal) == choice:
            out = dataclasses.replace(models, choice=choice, _anova_cache=dict(models._anova_cache))
            return _with_ordinal(table, out)
    return fit_ch3_models(table, choice)


def _with_ordinal(table: pd.DataFrame, models: Ch3Models) -> Ch3Models:
    """Refit only the ordinal model, in the variant of the models' choice."""
    data = table[~table["subject"].isin(models.choice.exclude)]
    variants, failed = fit_ordinal_variants(data, which=(models.choice.ordinal,))
    models.ordinal = variants.get(models.choice.ordinal)
    models.ordinal_variants = variants
    models.failed = {**{k: v for k, v in models.failed.items() if not k.startswith("ordinal_mas")}, **failed}
    return models


def run_sensitivity(table: pd.DataFrame, choices: list[AnalysisChoice] | None = None, *,
                    progress: bool = True) -> Sensitivity:
    """Fit the chapter-3 models under every choice and evaluate every finding.

    Parameters
    ----------
    table : pandas.DataFrame
        Output of :func:`stgmm_lib.stroke.analysis.subject_target_table`.
    choices : list of AnalysisChoice, optional
        Default: :func:`analysis_choices` (the thesis's reading first).
    progress : bool
        Show a progress bar.

    Returns
    -------
    Sensitivity
    """
    choices = analysis_choices() if choices is None else list(choices)
    labels = [c.label for c in choices]
    if len(set(labels)) != len(labels):
        raise ValueError(f"analysis choices need distinct labels, got {labels}")
    fitted: dict[AnalysisChoice, Ch3Models] = {}
    frames = []
    for choice in progress_bar(choices, desc="analysis choices", disable=not progress):
        models = _models(table, choice, fitted)
        fitted[choice] = models
        frames.append(evaluate_findings(models, FINDINGS).reset_index().assign(choice=choice.label))
    verdicts = pd.concat(frames, ignore_index=True)[["choice", "key", "section", "thesis", "shown", "regenerated",
                                                     "flags"]]
    return Sensitivity(verdicts, {c.label: fitted[c] for c in choices}, choices)
