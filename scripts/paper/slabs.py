"""scripts/paper/slabs.py: m1's partial images, for the cost model (model.py).

What the product does with them (common/cluster/cengine_swap.c, wengine.c,
bswap.c, cengine.c), which the model follows:

- m1 swaps only when p is a power of two (sw_bswap_rounds; measure lets
  every worker swap).  At p = 3 or 6 nothing is folded: every worker
  composites its slab of layers over the whole image and sends that
  partial, and the coordinator puts the p partials "over" each other in
  sw_cengine_finish, which measure times as the warp (so do m2's strips).
- A worker composites every scanline of the image in both modes (a swap
  frame must cover [0, height)); measure's rows column is the region it
  sends back (the image, or 1/p of it after the swap), not what it renders.
- Which worker time a deflate lands in: the partial (and the one image at
  p = 1) is deflated in the FRAME's handling, and so is round 0's half when
  swapping; the later rounds' halves and the final region in the swap's.
  And the render a worker reports for a partial includes the previous
  strip's deflate (wengine.c: render_ms = ms + enc_ms), but not when it
  swaps, so measure's render column splits the FRAME's handling differently
  in the two modes: the model fits the FRAME's handling whole.
- The bytes of a partial: a slab's partial deflates to fewer bytes than the
  image (thin slabs: fewer opaque, fewer distinct pixels), as a power of the
  slab's share of the volume: rho * pixels * share^kappa, rho the composited
  image's bytes a pixel.  kappa is fitted on the whole partials of p <= 3
  (m1 at p = 3; m2 at 2 and 3); in round r of a swap a worker sends half
  its region, the composite of 2^r slabs.  m2's cell rows are slabs too.
"""
import math


def rounds(p):
    """m1's binary-swap rounds at p (log2 p), or None where it does not swap."""
    m = int(round(math.log2(p))) if p >= 1 else -1
    return m if m >= 0 and 2 ** m == p else None


def sends_in_frame(p, swapped):
    """Whether the FRAME's handling deflates the worker's STRIP (the partial,
    or the image at p = 1) rather than a swap round."""
    return not swapped or p == 1


def peer_terms(p, share):
    """(pixels as a fraction of the image, share of the volume composited)
    of each half a swapping worker sends: round r, half of 1/2^r, 2^r slabs."""
    m = rounds(p) or 0
    return [(2.0 ** -(r + 1), min(1.0, share * 2 ** r)) for r in range(m)]


def kappa(terms, ratio, hi=8.0):
    """kappa >= 0 with sum(c * s^kappa) = ratio (bytes over the image's),
    by bisection (the sum falls as kappa grows: every s <= 1); None when
    ratio is outside what kappa in [0, hi] gives."""
    f = lambda k: sum(c * s ** k for c, s in terms if s > 0)
    if not terms or not (f(hi) <= ratio <= f(0.0)):
        return None
    lo = 0.0
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if f(mid) > ratio else (lo, mid)
    return (lo + hi) / 2


def over_pixels(fam, p, iw, ih, swapped, rows):
    """Pixels the coordinator puts "over" in sw_cengine_finish: m1's partials
    when it does not swap, m2's strips; none for the sheared methods."""
    if fam == "m1":
        return 0.0 if swapped else iw * ih * sum(1 for r in rows if r > 0)
    if fam == "m2":
        return iw * sum(rows)
    return 0.0


def worker_bytes(rho, kap, p, iw, ih, swapped, share):
    """One m1 worker's bytes predicted from its share of the volume: (to the
    coordinator, to its partners, deflated in the FRAME's handling)."""
    img = rho * iw * ih
    if p == 1:
        return img, 0.0, img
    if swapped:
        halves = [img * c * s ** kap for c, s in peer_terms(p, share)]
        return img / p, sum(halves), halves[0] if halves else 0.0
    part = img * share ** kap if share > 0 else 0.0
    return part, 0.0, part


def frame_kappas(frames, halves=False):
    """kappa of each measured frame: frames are (p, swapped, the p = 1
    image's bytes, [(share, bytes to the coordinator, bytes to partners)]
    per worker); the whole partials of the frames that do not swap, and
    with halves the halves swapped too.  (The model leaves the halves out:
    how an image's bytes split between its top and bottom halves depends on
    where the volume lies in it, which no partition tells; the whole
    partials give the same kappa at p = 3 as at 4 to 8 on every dataset.)"""
    out = []
    for p, swapped, full, ws in frames:
        if full <= 0 or p < 2:
            continue
        if not swapped:
            k = kappa([(1.0, s) for s, _, _ in ws], sum(b for _, b, _ in ws) / full)
        elif halves:
            k = kappa([t for s, _, _ in ws for t in peer_terms(p, s)], sum(b for _, _, b in ws) / full)
        else:
            continue
        if k is not None:
            out.append(k)
    return out


def frame_send(p, swapped, bfrom, bpeer, share, kap):
    """The bytes a measured worker deflated in its FRAME's handling: its
    STRIP's, or round 0's half of what it swapped (all of it at p = 2)."""
    if sends_in_frame(p, swapped):
        return bfrom
    t = [c * s ** kap for c, s in peer_terms(p, share)]
    return bpeer * t[0] / sum(t) if t and sum(t) > 0 else 0.0
