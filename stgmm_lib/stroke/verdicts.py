"""The findings of thesis 3.7 (with appendices A5-A6), each evaluated on fitted chapter-3 models.

A :class:`Finding` is a statement of the thesis (its text, as published) and a function that decides, from the
models of one :class:`~stgmm_lib.stroke.analysis.AnalysisChoice`, whether the data show it. Significance is judged
at the 5 % level (the thesis's "P-values of < .05 were used"), with the thesis's marginal code ° for 5-10 %; a
stated direction must agree too. Verdicts are computed, never typed in: they follow whatever data the models were
fitted to.

A verdict carries flags for what the inference rests on: ``singular`` (a model with subject SD 0, whose
between-subject tests count rows as independent), ``separation`` (an ordinal fit whose estimates are not to be
trusted) and ``not estimable``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from stgmm_lib.stats.ordinal import mas_to_numeric
from stgmm_lib.stroke.analysis import (KLD_JOINTS, MEASURES, Ch3Models, group_difference, pair, term_meaning,
                                       within_group_pairs)

__all__ = ["Verdict", "Finding", "FINDINGS", "evaluate_findings", "findings", "ALPHA"]

ALPHA = 0.05
"""Significance level of every verdict."""


@dataclass(frozen=True)
class Verdict:
    """Whether the data show a finding.

    Attributes
    ----------
    shown : bool or None
        None when the finding cannot be evaluated (a model missing or not estimable).
    detail : str
        The numbers behind the verdict.
    flags : tuple of str
        ``"singular"``, ``"separation"``, ``"not estimable"``.
    """

    shown: bool | None
    detail: str
    flags: tuple = ()


@dataclass(frozen=True)
class Finding:
    """One finding of the thesis and how to check it."""

    key: str
    section: str
    claim: str
    evaluate: Callable[[Ch3Models], Verdict]


def _p(p: float) -> str:
    return "p = n/a" if not np.isfinite(p) else f"p = {p:.2g}"


def _missing(models: Ch3Models, *names: str, source: str = "fits") -> Verdict | None:
    for name in names:
        if name not in getattr(models, source):
            reason = models.failed.get(name, "not fitted")
            return Verdict(None, f"{name}: {reason}")
    return None


def _singular_flag(models: Ch3Models, *names: str) -> tuple:
    return ("singular",) if any(models.singular(n) for n in names) else ()


# --------------------------------------------------------------------------- finding factories


def _pattern(name: str, expected: dict, direction: int = 0) -> Callable[[Ch3Models], Verdict]:
    """Terms significant (True) or not (False) as the thesis says, and the stroke - control sign if given."""
    def evaluate(models: Ch3Models) -> Verdict:
        missing = _missing(models, name)
        if missing:
            return missing
        ps = {term: models.p(name, term) for term in expected}
        shown = all((ps[t] < ALPHA) == sig for t, sig in expected.items())
        detail = ", ".join(f"{t} {_p(p)}" for t, p in ps.items())
        if direction:
            diff, _ = group_difference(models, name)
            shown = shown and np.sign(diff) == direction
            detail = f"stroke - control {diff:+.3g}; {detail}"
        return Verdict(bool(shown), detail, _singular_flag(models, name))
    return evaluate


def _group_effect(name: str, *, source: str = "fits") -> Callable[[Ch3Models], Verdict]:
    """Stroke above control: positive difference and a significant group effect."""
    def evaluate(models: Ch3Models) -> Verdict:
        where = source
        if source == "without" and name not in models.without:
            if not models.choice.exclude:  # no refit: the subject is not in the data, or none was named
                who = models.choice.refit_without
                return Verdict(None, "no exclusion refit" if who is None else f"{who} is not in the data")
            where = "fits"  # every model already leaves the subject out
        missing = _missing(models, name, source=where)
        if missing:
            return missing
        diff, p = group_difference(models, name, source=where)
        singular = getattr(models, where)[name].singular
        return Verdict(bool(diff > 0 and p < ALPHA), f"stroke - control {diff:+.3g}, {_p(p)}",
                       ("singular",) if singular else ())
    return evaluate


def _within(name: str, group: str, rule: Callable[[pd.DataFrame], tuple[bool, str]]) -> Callable:
    """A statement about the Holm-adjusted target pairs within one group."""
    def evaluate(models: Ch3Models) -> Verdict:
        pairs = within_group_pairs(models, name, group)
        if pairs is None:
            model = f"{group}_{name}" if models.choice.within == "separate" else name
            return Verdict(None, f"{model}: {models.failed.get(model, 'not fitted')}")
        shown, detail = rule(pairs)
        model = f"{group}_{name}" if models.choice.within == "separate" else name
        return Verdict(None if shown is None else bool(shown), detail, _singular_flag(models, model))
    return evaluate


def _pairs_rule(significant: dict, *, marginal: tuple = (), lower: tuple = ()) -> Callable:
    """Pairs ``(a, b)`` significant (True) or not (False); ``marginal`` pairs at .05 <= p < .1;
    ``lower`` pairs with ``a`` below ``b``."""
    def rule(pairs: pd.DataFrame) -> tuple[bool | None, str]:
        shown, parts = True, []
        for (a, b), sig in significant.items():
            diff, p = pair(pairs, a, b)
            if not np.isfinite(p):
                return None, f"{a}-{b}: a target is missing"
            if (a, b) in marginal:
                shown &= ALPHA <= p < 0.1
            else:
                shown &= (p < ALPHA) == sig
            if (a, b) in lower:
                shown &= diff < 0
            parts.append(f"{a}-{b} {diff:+.3g} ({_p(p)})")
        return shown, "; ".join(parts)
    return rule


def _no_differences(targets: tuple) -> Callable:
    """No pair among ``targets`` differs."""
    pairs_ = [(a, b) for i, a in enumerate(targets) for b in targets[i + 1:]]
    return _pairs_rule({p: False for p in pairs_})


def _mas_relation(models: Ch3Models) -> Verdict:
    """Biceps MAS term significant and higher grades with higher EE KLD."""
    missing = _missing(models, "mas_EE")
    if missing:
        return missing
    fit = models.fits["mas_EE"]
    term = "mas_biceps" if models.choice.mas == "factor" else "mas_biceps_score"
    p = models.p("mas_EE", term)
    if models.choice.mas == "factor":
        emm = fit.emmeans(term, ddf=models.choice.ddf)
        slope = float(np.polyfit(mas_to_numeric(emm[term]), emm["estimate"], 1)[0])
        trend = f"trend of the grade means {slope:+.3g} per grade"
    else:
        slope = float(fit.beta[fit.coef_names.index(term)])
        trend = f"slope {slope:+.3g} per grade"
    return Verdict(bool(p < ALPHA and slope > 0), f"{_p(p)}, {trend}", _singular_flag(models, "mas_EE"))


def _mas_triceps(models: Ch3Models) -> Verdict:
    """Triceps MAS term not significant."""
    missing = _missing(models, "mas_EE")
    if missing:
        return missing
    p = models.p("mas_EE", "mas_triceps" if models.choice.mas == "factor" else "mas_triceps_score")
    return Verdict(bool(p >= ALPHA), _p(p), _singular_flag(models, "mas_EE"))


def _mas_target(models: Ch3Models) -> Verdict:
    """Target and Biceps MAS x target both significant; says where 'target' is tested."""
    missing = _missing(models, "mas_EE")
    if missing:
        return missing
    inter = "mas_biceps:target" if models.choice.mas == "factor" else "mas_biceps_score:target"
    pt, pi = models.p("mas_EE", "target"), models.p("mas_EE", inter)
    meaning = term_meaning(models.fits["mas_EE"], "target", models.centred.get("mas_EE"))
    return Verdict(bool(pt < ALPHA and pi < ALPHA), f"target {_p(pt)} ({meaning}); MAS x target {_p(pi)}",
                   _singular_flag(models, "mas_EE"))


def _fma_none(models: Ch3Models) -> Verdict:
    names = [f"fma_{j}" for j in KLD_JOINTS]
    missing = _missing(models, *names)
    if missing:
        return missing
    ps = {j: models.p(f"fma_{j}", "fma") for j in KLD_JOINTS}
    return Verdict(bool(all(p >= ALPHA for p in ps.values())), ", ".join(f"{j} {_p(p)}" for j, p in ps.items()),
                   _singular_flag(models, *names))


def _fma_covariates(models: Ch3Models) -> Verdict:
    """Time and the final angle significant in each FMA model."""
    names = [f"fma_{j}" for j in KLD_JOINTS]
    missing = _missing(models, *names)
    if missing:
        return missing
    shown, parts = True, []
    for j in KLD_JOINTS:
        name = f"fma_{j}"
        final = MEASURES[f"{j} FA"]  # the model's column of the final angle (shoulder: the thesis's form)
        pt, pf = models.p(name, "movement_time_s"), models.p(name, final)
        shown &= pt < ALPHA and pf < ALPHA
        where = term_meaning(models.fits[name], final, models.centred.get(name))
        parts.append(f"{j}: time {_p(pt)}, FA {_p(pf)}" + (f" ({where})" if where else ""))
    return Verdict(bool(shown), "; ".join(parts), _singular_flag(models, *names))


def _ordinal(models: Ch3Models) -> Verdict:
    """EE KLD significant, EE final angle and time not."""
    fit = models.ordinal
    if fit is None:
        key = "ordinal_mas" if models.choice.ordinal == "rows" else f"ordinal_mas ({models.choice.ordinal})"
        return Verdict(None, models.failed.get(key, "not fitted"))
    coef = fit.coefficients.set_index("term")["p"]
    detail = (f"EE KLD {_p(coef['kld_EE'])}, EE FA {_p(coef['final_EE_deg'])}, "
              f"time {_p(coef['movement_time_s'])}")
    if hasattr(fit, "estimable") and not fit.estimable:
        return Verdict(None, "random intercept not estimable (reason in table_ordinal_mas)", ("not estimable",))
    shown = coef["kld_EE"] < ALPHA and coef["final_EE_deg"] >= ALPHA and coef["movement_time_s"] >= ALPHA
    if fit.separation.trusted:
        return Verdict(bool(shown), detail)
    kind = "separation" if fit.separation.separated else "near-separation"
    return Verdict(bool(shown), f"{detail} ({kind}: not to be trusted)", ("separation",))


def _a62_stroke(models: Ch3Models) -> Verdict:
    """Within stroke, no far target differs from FC in any final angle or in time."""
    shown, parts, flags = True, [], set()
    for m in ("EE FA", "SA FA", "SE FA", "Time"):
        v = _within(m, "stroke", _pairs_rule({("FCL", "FC"): False, ("FIL", "FC"): False}))(models)
        if v.shown is None:
            return v
        shown &= v.shown
        flags.update(v.flags)
        parts.append(f"{m}: {v.detail}")
    return Verdict(bool(shown), "; ".join(parts), tuple(sorted(flags)))


# --------------------------------------------------------------------------- the findings

_KLD_DIFF = {"EE": "21.61, P < 0.05", "SA": "20.25, P < 0.01", "SE": "47.22, P < 0.001"}

FINDINGS: tuple[Finding, ...] = (
    *(Finding(f"kld_{j}_group", "3.7", f"{j} KLD: stroke above control (group effect; difference {_KLD_DIFF[j]})",
              _group_effect(f"kld_{j}")) for j in KLD_JOINTS),
    *(Finding(f"kld_{j}_group_without_s5", "3.7",
              f"{j} KLD: stroke above control even without Subject 5 (P < 0.001)",
              _group_effect(f"kld_{j}", source="without")) for j in KLD_JOINTS),
    *(Finding(f"kld_{j}_target", "3.7", f"{j} KLD: no main effect of target and no interaction",
              _pattern(f"kld_{j}", {"target": False, "group:target": False})) for j in KLD_JOINTS),
    Finding("trunk", "3.7", "Trunk: group, target and interaction P < 0.001; stroke uses more trunk",
            _pattern("Trunk", {"group": True, "target": True, "group:target": True}, direction=1)),
    Finding("trunk_control", "3.7", "Trunk: no difference between targets within the control group",
            _within("Trunk", "control", _no_differences(("NC", "FC", "FCL", "FIL")))),
    Finding("time", "3.7.2", "Time: only a group effect (P < 0.001), stroke slower",
            _pattern("Time", {"group": True, "target": False, "group:target": False}, direction=1)),
    Finding("ee_fa", "3.7.2", "EE FA: group P < 0.01, target P < 0.001, interaction P < 0.001; stroke below control "
            "(Table 1, A5.2)", _pattern("EE FA", {"group": True, "target": True, "group:target": True},
                                        direction=-1)),
    Finding("ee_fa_stroke", "3.7.2", "EE FA within stroke: NC lower than every far target, far targets alike",
            _within("EE FA", "stroke", _pairs_rule(
                {("NC", "FC"): True, ("NC", "FCL"): True, ("NC", "FIL"): True, ("FC", "FCL"): False,
                 ("FC", "FIL"): False, ("FCL", "FIL"): False},
                lower=(("NC", "FC"), ("NC", "FCL"), ("NC", "FIL"))))),
    Finding("sa_fa", "3.7.2", "SA FA: no group effect; target and interaction P < 0.001",
            _pattern("SA FA", {"group": False, "target": True, "group:target": True})),
    Finding("se_fa", "3.7.2", "SE FA: group P < 0.001, target P < 0.05, interaction P < 0.05; stroke higher",
            _pattern("SE FA", {"group": True, "target": True, "group:target": True}, direction=1)),
    Finding("se_fa_stroke", "3.7.2", "SE FA within stroke: no difference between targets",
            _within("SE FA", "stroke", _no_differences(("NC", "FC", "FCL", "FIL")))),
    Finding("mas_biceps", "3.7.1", "EE KLD related to Biceps MAS (P < 0.05), higher MAS with higher KLD",
            _mas_relation),
    Finding("mas_triceps", "3.7.1", "EE KLD not related to Triceps MAS", _mas_triceps),
    Finding("mas_target", "3.7.1", "MAS model: target P < 0.001 and Biceps MAS x target P < 0.001", _mas_target),
    Finding("fma_none", "3.7.1", "No effect of FMA on EE, SA or SE KLD", _fma_none),
    Finding("fma_covariates", "3.7.1", "FMA models: time (P < 0.001) and final angle (P < 0.05) significant",
            _fma_covariates),
    Finding("ordinal", "3.7.1", "Ordinal Biceps MAS model: only EE KLD significant (P < 0.001), EE FA and time not",
            _ordinal),
    Finding("a5_ee_kld", "A5.1", "Stroke EE KLD: NC differs from FC (**)",
            _within("kld_EE", "stroke", _pairs_rule({("NC", "FC"): True}))),
    Finding("a5_sa_kld", "A5.1", "Stroke SA KLD: NC vs FC marginal (°, 0.05 <= P < 0.1)",
            _within("kld_SA", "stroke", _pairs_rule({("NC", "FC"): False}, marginal=(("NC", "FC"),)))),
    Finding("a5_se_kld", "A5.1", "Stroke SE KLD: NC and FC alike",
            _within("kld_SE", "stroke", _pairs_rule({("NC", "FC"): False}))),
    Finding("a6_ee_kld", "A6.1", "Stroke EE KLD: far targets alike",
            _within("kld_EE", "stroke", _no_differences(("FC", "FCL", "FIL")))),
    Finding("a6_sa_kld", "A6.1", "Stroke SA KLD: FIL differs from FC (*), FCL does not",
            _within("kld_SA", "stroke", _pairs_rule({("FIL", "FC"): True, ("FCL", "FC"): False}))),
    Finding("a6_se_kld", "A6.1", "Stroke SE KLD: FCL differs from FC (**), FIL does not",
            _within("kld_SE", "stroke", _pairs_rule({("FCL", "FC"): True, ("FIL", "FC"): False}))),
    Finding("a6_stroke", "A6.2", "Stroke: final angles and time alike at FC, FCL and FIL", _a62_stroke),
    Finding("a6_control_ee", "A6.2", "Control EE FA: FCL and FIL below FC (***)",
            _within("EE FA", "control", _pairs_rule({("FCL", "FC"): True, ("FIL", "FC"): True},
                                                    lower=(("FCL", "FC"), ("FIL", "FC"))))),
)
"""The findings of 3.7, A5 and A6, in the thesis's order."""


def evaluate_findings(models: Ch3Models, findings: tuple = FINDINGS) -> pd.DataFrame:
    """Every finding's verdict on one set of models.

    Returns
    -------
    pandas.DataFrame
        Index ``key``; ``section, thesis, regenerated, shown, flags``.
    """
    rows = []
    for f in findings:
        v = f.evaluate(models)
        rows.append({"key": f.key, "section": f.section, "thesis": f.claim, "regenerated": v.detail,
                     "shown": v.shown, "flags": ", ".join(v.flags)})
    return pd.DataFrame(rows).set_index("key")


def findings(table: pd.DataFrame, models: Ch3Models) -> pd.DataFrame:
    """Each finding of thesis 3.7 beside the value computed here, under the models' analysis choice.

    Parameters
    ----------
    table : pandas.DataFrame
        The subject x target table the models were fitted to (kept for the call's symmetry with the tables).
    models : Ch3Models

    Returns
    -------
    pandas.DataFrame
        Index: finding key; columns ``thesis`` (as published), ``regenerated`` (computed here), ``shown`` (bool, or
        None when it cannot be evaluated), ``flags``.
    """
    return evaluate_findings(models)[["thesis", "regenerated", "shown", "flags"]]
