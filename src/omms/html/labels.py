"""The figure spec's matplotlib vocabulary in the browser's: mathtext labels as HTML
(what plotly draws in its titles and legends), matplotlib colours and line styles as
CSS and plotly's."""
from __future__ import annotations

import re

from markupsafe import Markup, escape
from matplotlib import colors as mcolors

__all__ = ["html_label", "plain_label", "css_colour", "css_rgba", "dash", "sub_parts"]

_GREEK = {"alpha": "α", "beta": "β", "gamma": "γ", "delta": "δ", "epsilon": "ε",
          "zeta": "ζ", "eta": "η", "theta": "θ", "kappa": "κ", "lambda": "λ", "mu": "μ",
          "nu": "ν", "xi": "ξ", "pi": "π", "rho": "ρ", "sigma": "σ", "tau": "τ",
          "phi": "φ", "chi": "χ", "psi": "ψ", "omega": "ω", "Gamma": "Γ", "Delta": "Δ",
          "Theta": "Θ", "Lambda": "Λ", "Pi": "Π", "Sigma": "Σ", "Phi": "Φ", "Psi": "Ψ",
          "Omega": "Ω", "cdot": "·", "times": "×", "pm": "±", "circ": "°"}
_TOKEN = re.compile(r"\\([A-Za-z]+)|\\(.)|([_^])|(\{)|(\})|([^\\_^{}]+)")


def _group(s: str, i: int) -> tuple[str, int]:
    """The argument of ``_`` or ``^`` at ``s[i]``: a ``{...}`` group or one character
    (or one ``\\name``); returns it and the index after it."""
    if i < len(s) and s[i] == "{":
        depth, j = 1, i + 1
        while j < len(s) and depth:
            depth += {"{": 1, "}": -1}.get(s[j], 0)
            j += 1
        return s[i + 1:j - 1], j
    m = re.match(r"\\[A-Za-z]+|.", s[i:])
    return (m.group(0), i + len(m.group(0))) if m else ("", i)


def _math(s: str) -> str:
    """One ``$...$`` of mathtext as HTML (escaped)."""
    out, i = [], 0
    while i < len(s):
        m = _TOKEN.match(s, i)
        if m is None:                  # pragma: no cover - the pattern takes any character
            out.append(str(escape(s[i])))
            i += 1
            continue
        name, char, script, _open, _close, text = m.groups()
        i = m.end()
        if name:
            out.append(_GREEK.get(name, name))
        elif char:
            out.append(str(escape(char)))
        elif script:
            arg, i = _group(s, i)
            tag = "sub" if script == "_" else "sup"
            out.append(f"<{tag}>{_math(arg)}</{tag}>")
        elif text:
            out.append(str(escape(text)))
    return "".join(out)


def html_label(text: str) -> Markup:
    """A matplotlib label (``"$u_1$ [V]"``, ``r"$\\theta_1 - \\theta_{1d}$"``) as HTML:
    Greek letters, ``<sub>`` and ``<sup>``; the text outside ``$...$`` escaped."""
    parts = re.split(r"(\$[^$]*\$)", str(text))
    return Markup("".join(_math(p[1:-1]) if len(p) > 1 and p[0] == p[-1] == "$"
                          else str(escape(p)) for p in parts))


def plain_label(text: str) -> str:
    """A label without markup (for a tooltip): ``"u<sub>1</sub>"`` -> ``"u1"``."""
    return re.sub(r"<[^>]+>", "", str(html_label(text))).replace("&amp;", "&") \
        .replace("&lt;", "<").replace("&gt;", ">").replace("&#34;", '"').replace("&#39;", "'")


def sub_parts(text: str) -> list[tuple[str, bool]]:
    """A label with ``<sub>...</sub>`` as ``[(text, subscript?)]`` (an SVG ``tspan`` each)."""
    out = []
    for k, piece in enumerate(re.split(r"<sub>(.*?)</sub>", str(text))):
        if piece:
            out.append((piece, k % 2 == 1))
    return out


def css_colour(c) -> str:
    """A matplotlib colour ("C0", "tab:red", "0.35", "k", an RGB tuple) as ``#rrggbb``."""
    return mcolors.to_hex(c)


def css_rgba(c, alpha: float) -> str:
    """A matplotlib colour with ``alpha`` as ``rgba(r,g,b,a)``."""
    r, g, b = (round(255 * x) for x in mcolors.to_rgb(c))
    return f"rgba({r},{g},{b},{alpha:.3g})"


_DASH = {"--": "dash", ":": "dot", "-.": "dashdot", "-": "solid", "solid": "solid",
         "dashed": "dash", "dotted": "dot", "dashdot": "dashdot"}


def dash(style: str) -> str:
    """A matplotlib line style as plotly's ``line.dash``."""
    return _DASH.get(style, "solid")
