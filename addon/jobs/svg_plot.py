"""Small SVG charts without a plotting library (the quality report's ``error_vs_time.svg``,
written where Blender's Python has no matplotlib): panels side by side, each with linear or
log axes, decade ticks and a grid, series of markers and lines with notes beside their
points, a legend and titles. Pure functions from numbers to SVG text: a
value that is not a finite number (or not positive on a log axis) is left out, never
written, and a panel with nothing in it still draws its axes."""
from __future__ import annotations

import html
import math
from dataclasses import dataclass

# matplotlib's tab20 and tab10, so a report reads as it did when matplotlib drew it
TAB20 = ("#1f77b4", "#aec7e8", "#ff7f0e", "#ffbb78", "#2ca02c", "#98df8a", "#d62728", "#ff9896", "#9467bd",
         "#c5b0d5", "#8c564b", "#c49c94", "#e377c2", "#f7b6d2", "#7f7f7f", "#c7c7c7", "#bcbd22", "#dbdb8d",
         "#17becf", "#9edae5")
TAB10 = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
         "#17becf")
MARKERS = "os^vD<>ph*"
# polygon markers: corners, rotation (degrees; SVG's y points down, so -90 is up), star
POLYGONS = {"s": (4, 45, False), "^": (3, -90, False), "v": (3, 90, False), "D": (4, 0, False),
            "<": (3, 180, False), ">": (3, 0, False), "p": (5, -90, False), "h": (6, -90, False),
            "*": (5, -90, True)}
DASHES = {"solid": "", "dashed": "6,4", "dotted": "1.5,3"}
LARGEST = 1e300                     # beyond this a value is treated as not finite (its span would overflow)
FONT_PX = 11
CHAR_PX = 6.3                       # a sans-serif character's mean width at FONT_PX, for the legend's size


@dataclass(frozen=True)
class Series:
    """``points`` (x, y) in the order the line joins them; ``marker`` one of MARKERS, "x"
    or "" (none); ``line`` "", "solid", "dashed" or "dotted"; ``notes`` (x, y, text) written
    beside those points."""
    label: str
    points: tuple
    colour: str = TAB10[0]
    marker: str = "o"
    line: str = ""
    notes: tuple = ()


@dataclass(frozen=True)
class Panel:
    title: str
    xlabel: str
    ylabel: str
    series: tuple = ()
    xlog: bool = False
    ylog: bool = False


# -- numbers ----------------------------------------------------------------------------------
def usable(value, log: bool = False) -> bool:
    """A finite number (positive on a log axis): what may be drawn."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    return math.isfinite(value) and abs(value) < LARGEST and (value > 0 or not log)


def usable_points(points, xlog: bool, ylog: bool) -> list:
    return [(float(x), float(y)) for x, y, *_ in points if usable(x, xlog) and usable(y, ylog)]


def _along(value: float, log: bool) -> float:
    return math.log10(value) if log else value


def data_range(values, log: bool, pad: float = 0.05) -> tuple:
    """(lo, hi) holding every usable value with ``pad`` of the span either side (in log10
    on a log axis); one value gets a span around it, none the range 0..1 (1..10 on log)."""
    shown = [_along(v, log) for v in values if usable(v, log)]
    if not shown:
        lo, hi = 0.0, 1.0
    else:
        lo, hi = min(shown), max(shown)
        if hi == lo:
            half = 0.5 if log else max(abs(lo) * 0.1, 0.05)
            lo, hi = lo - half, hi + half
        else:
            lo, hi = lo - pad * (hi - lo), hi + pad * (hi - lo)
    return (10.0 ** lo, 10.0 ** hi) if log else (lo, hi)


@dataclass(frozen=True)
class Scale:
    """Data ``lo``..``hi`` onto pixels ``start``..``end`` (for y, start is the bottom)."""
    lo: float
    hi: float
    start: float
    end: float
    log: bool = False

    def __call__(self, value: float) -> float:
        a, b = _along(self.lo, self.log), _along(self.hi, self.log)
        return self.start + (_along(value, self.log) - a) / (b - a) * (self.end - self.start)


def _nice_step(span: float) -> float:
    raw = span / 5.0
    magnitude = 10.0 ** math.floor(math.log10(raw))
    return next(m * magnitude for m in (1.0, 2.0, 2.5, 5.0, 10.0) if m * magnitude >= raw * 0.999)


def ticks(lo: float, hi: float, log: bool) -> tuple:
    """(major, minor) tick values inside lo..hi: on a log axis the decades (with 2x and 5x
    labelled when fewer than two decades show, linear steps when even those are fewer than
    two) and 2..9x between; linear, steps of 1, 2, 2.5 or 5 times a power of ten."""
    if not log:
        step = _nice_step(hi - lo)
        first, last = math.ceil(lo / step - 1e-9), math.floor(hi / step + 1e-9)
        return [_tidy(k * step) for k in range(first, last + 1)], []
    a, b = math.floor(math.log10(lo)), math.ceil(math.log10(hi))
    stride = max(1, math.ceil((b - a) / 10))             # at most ~10 decades labelled
    decades = [10.0 ** k for k in range(a, b + 1)]
    major = [d for d in decades[::stride] if lo <= d <= hi]
    minor = [_tidy(m * d) for d in decades for m in range(2, 10) if lo <= m * d <= hi] if stride == 1 else []
    if len(major) < 2:
        major = sorted(major + [v for v in minor if f"{v:e}"[0] in "25"])
        minor = [v for v in minor if v not in major]
    if len(major) < 2:                                   # a narrow range: linear steps label it
        major = ticks(lo, hi, False)[0]
        return major, [v for v in minor if v not in major]
    return major, minor


def _tidy(value: float) -> float:
    return float(f"{value:.12g}") + 0.0                  # 0.30000000000000004 -> 0.3, -0.0 -> 0.0


def tick_label(value: float) -> str:
    return f"{_tidy(value):g}"


# -- elements ---------------------------------------------------------------------------------
def _n(value: float) -> str:
    if not math.isfinite(value):
        raise ValueError(f"a coordinate that is not finite ({value}) reached the SVG")
    text = f"{value:.1f}"
    return text[:-2] if text.endswith(".0") else text


def _text(x: float, y: float, text: str, size: float = FONT_PX, anchor: str = "start", extra: str = "") -> str:
    return (f'<text x="{_n(x)}" y="{_n(y)}" font-size="{size:g}" text-anchor="{anchor}"{extra}>'
            f'{html.escape(text)}</text>')


def _stroke(colour: str, line: str, width: float = 1.5) -> str:
    dash = DASHES.get(line, "")
    return (f'stroke="{html.escape(colour)}" stroke-width="{width:g}" fill="none"'
            + (f' stroke-dasharray="{dash}"' if dash else ""))


def _polyline(points: list, colour: str, line: str, width: float = 1.5) -> str:
    joined = " ".join(f"{_n(x)},{_n(y)}" for x, y in points)
    return f'<polyline points="{joined}" {_stroke(colour, line, width)}/>'


def marker(kind: str, x: float, y: float, colour: str, radius: float = 4.0) -> str:
    """One marker centred on (x, y) pixels: a circle, an "x", or a POLYGONS shape."""
    colour = html.escape(colour)
    if kind == "o":
        return f'<circle cx="{_n(x)}" cy="{_n(y)}" r="{radius:g}" fill="{colour}"/>'
    if kind == "x":
        r = radius * 0.9
        return (f'<path d="M{_n(x - r)},{_n(y - r)}L{_n(x + r)},{_n(y + r)}M{_n(x - r)},{_n(y + r)}'
                f'L{_n(x + r)},{_n(y - r)}" stroke="{colour}" stroke-width="1.5"/>')
    corners, turn, star = POLYGONS[kind]
    count = corners * 2 if star else corners
    at = []
    for i in range(count):
        angle = math.radians(turn + 360.0 * i / count)
        reach = radius * (1.3 if star else 1.15) * (0.45 if star and i % 2 else 1.0)
        at.append(f"{_n(x + reach * math.cos(angle))},{_n(y + reach * math.sin(angle))}")
    return f'<polygon points="{" ".join(at)}" fill="{colour}"/>'


def _sample(entry, x: float, y: float) -> list:
    """The legend's picture of a series or a rule, 24 px wide, centred on y."""
    line = entry.line
    parts = [_polyline([(x, y), (x + 24, y)], entry.colour, line)] if line else []
    if isinstance(entry, Series) and entry.marker:
        parts.append(marker(entry.marker, x + 12, y, entry.colour))
    return parts


def legend_size(entries: list, height: float) -> tuple:
    """(columns, column width px) for ``entries`` in rows of 15 px within ``height``."""
    if not entries:
        return 0, 0.0
    columns = max(1, math.ceil(len(entries) * 15.0 / max(height, 15.0)))
    return columns, 34.0 + CHAR_PX * max(len(e.label) for e in entries)


def legend(entries: list, x: float, y: float, height: float) -> list:
    columns, width = legend_size(entries, height)
    if not columns:
        return []
    per_column = math.ceil(len(entries) / columns)
    out = [f'<rect x="{_n(x)}" y="{_n(y)}" width="{_n(columns * width + 6)}" height="{_n(per_column * 15 + 6)}" '
           f'fill="white" stroke="#cccccc"/>']
    for i, entry in enumerate(entries):
        left, middle = x + 6 + (i // per_column) * width, y + 3 + (i % per_column) * 15 + 7.5
        out += _sample(entry, left, middle)
        out.append(_text(left + 30, middle + 4, entry.label, size=FONT_PX - 1))
    return out


def note_texts(notes: list, right: float, size: float = 8.0) -> list:
    """Notes (x, y pixels, text) up and right of their points, unclipped as matplotlib's
    annotations are: left of the point where the text would cross ``right``, and moved up
    a line while it would lie on a note already placed."""
    placed, out = [], []
    for x, y, text in notes:
        wide = len(text) * size * 0.6
        before = x + 4 + wide > right
        at_x, at_y = (x - 4 - wide if before else x + 4), y - 4
        while any(abs(at_x - px) < wide and abs(at_y - py) < size for px, py in placed):
            at_y -= size + 1
        placed.append((at_x, at_y))
        out.append(_text(at_x + (wide if before else 0.0), at_y, text, size=size, anchor="end" if before else "start"))
    return out


def panel(spec: Panel, x0: float, y0: float, width: float, height: float, clip: str = "clip0") -> list:
    """One panel's elements inside the box (x0, y0, width, height): title, plot area with
    grid and ticks, axis labels, the series (clipped to the area; ``clip`` names
    that clip path), the notes, the legend at the right."""
    drawn = [(s, usable_points(s.points, spec.xlog, spec.ylog)) for s in spec.series]
    drawn = [(s, p) for s, p in drawn if p]
    entries = [s for s, _ in drawn]
    top, bottom = y0 + 30.0, y0 + height - 45.0
    columns, column = legend_size(entries, bottom - top)
    left, right = x0 + 62.0, x0 + width - 12.0 - (columns * column + 10.0 if columns else 0.0)
    xs = [x for _, p in drawn for x, _ in p]
    ys = [y for _, p in drawn for _, y in p]
    sx = Scale(*data_range(xs, spec.xlog), left, right, spec.xlog)
    sy = Scale(*data_range(ys, spec.ylog), bottom, top, spec.ylog)
    out = ['<g class="panel">', _text((left + right) / 2, y0 + 18, spec.title, size=FONT_PX + 2, anchor="middle"),
           f'<clipPath id="{clip}"><rect x="{_n(left)}" y="{_n(top)}" width="{_n(right - left)}" '
           f'height="{_n(bottom - top)}"/></clipPath>']
    for axis, scale, log, name in (("x", sx, spec.xlog, "xtick"), ("y", sy, spec.ylog, "ytick")):
        major, minor = ticks(scale.lo, scale.hi, log)
        for value, opacity in [(v, 0.35) for v in major] + [(v, 0.15) for v in minor]:
            at = _n(scale(value))
            ends = (f'x1="{at}" y1="{_n(top)}" x2="{at}" y2="{_n(bottom)}"' if axis == "x"
                    else f'x1="{_n(left)}" y1="{at}" x2="{_n(right)}" y2="{at}"')
            out.append(f'<line {ends} stroke="#b0b0b0" stroke-opacity="{opacity:g}"/>')
        for value in major:
            label = tick_label(value)
            out.append(_text(scale(value), bottom + 15, label, anchor="middle", extra=f' class="{name}"')
                       if axis == "x" else
                       _text(left - 5, scale(value) + 4, label, anchor="end", extra=f' class="{name}"'))
    out.append(f'<rect class="plot-area" x="{_n(left)}" y="{_n(top)}" width="{_n(right - left)}" '
               f'height="{_n(bottom - top)}" fill="none" stroke="#333333"/>')
    out.append(_text((left + right) / 2, bottom + 34, spec.xlabel, anchor="middle"))
    middle = (top + bottom) / 2
    out.append(_text(x0 + 14, middle, spec.ylabel, anchor="middle",
                     extra=f' transform="rotate(-90 {_n(x0 + 14)} {_n(middle)})"'))
    out.append(f'<g clip-path="url(#{clip})">')
    for series, points in drawn:
        pixels = [(sx(x), sy(y)) for x, y in points]
        out.append(f'<g class="series"><title>{html.escape(series.label)}</title>')
        if series.line and len(pixels) > 1:
            out.append(_polyline(pixels, series.colour, series.line, 1.0 if series.line == "dashed" else 1.5))
        if series.marker:
            out += [marker(series.marker, x, y, series.colour) for x, y in pixels]
        out.append("</g>")
    out.append("</g>")
    notes = [(sx(x), sy(y), str(text)) for series, _ in drawn for x, y, text in series.notes
             if usable(x, spec.xlog) and usable(y, spec.ylog)]
    out += note_texts(notes, right)
    if entries:
        out += legend(entries, right + 10.0, top, bottom - top)
    out.append("</g>")
    return out


def figure(panels: list, widths: tuple = (), width: float = 1400, height: float = 600) -> str:
    """The SVG document of ``panels`` side by side, sharing ``width`` in the ratios
    ``widths`` (equal when not given)."""
    widths = widths or (1,) * len(panels)
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width:g}" height="{height:g}" '
           f'viewBox="0 0 {width:g} {height:g}" font-family="sans-serif">',
           f'<rect width="{width:g}" height="{height:g}" fill="white"/>']
    x = 0.0
    for i, (spec, share) in enumerate(zip(panels, widths)):
        box = width * share / sum(widths)
        out += panel(spec, x, 0.0, box, height, clip=f"plot{i}")
        x += box
    out.append("</svg>")
    return "\n".join(out) + "\n"
