"""Bag-of-features encoding of per-segment local descriptor sets."""

from __future__ import annotations

import numbers
from collections.abc import Iterable

import numpy as np
from joblib import Parallel, delayed
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.cluster import MiniBatchKMeans
from sklearn.utils import check_random_state
from sklearn.utils.validation import check_is_fitted

from ._segments import RaggedArray, _first_bad_row, _from_blocks
from .base import SegmentInputMixin
from .utils._progress import progress
from .utils._sklearn import N_JOBS, Interval, StrOptions, _fit_context

__all__ = ["BagOfFeaturesEncoder"]

# float64 cells of the (rows x n_words) distance block of one encoding chunk
_CHUNK_CELLS = 1 << 22  # float64 cells per chunk (32 MiB) of block + distances


def check_descriptors(X, *, estimator=None, input_name="X", n_features=None):
    """Validate ragged descriptor input and return a float :class:`RaggedArray`.

    Accepts a :class:`~sklearn_mls.RaggedArray` (or a ``SegmentArray``), a
    list/tuple of 2-D arrays or a 1-D object array of 2-D arrays. Sets with
    zero descriptors are allowed; non-finite values, a wrong column count and
    non-numeric blocks raise ``ValueError`` naming the segment.
    """
    name = type(estimator).__name__ if estimator is not None else "this stage"
    if isinstance(X, RaggedArray):
        R = X
        if not np.issubdtype(R.dtype, np.number) or R.dtype == bool:
            raise ValueError(
                f"{input_name}: descriptors must be numeric, got {R.dtype}."
            )
    elif isinstance(X, np.ndarray) and X.dtype != object:
        raise TypeError(
            f"{input_name} must be a collection of descriptor sets (RaggedArray, "
            f"list of 2-D arrays or 1-D object array) for {name}, got a numeric "
            f"array of shape {X.shape}. Wrap one set as [descriptors]."
        )
    elif isinstance(X, Iterable) and not isinstance(X, (str, bytes, dict)):

        def check_set(a, i):
            if a.ndim != 2 and not (a.ndim == 1 and a.size == 0):
                raise ValueError(
                    f"{input_name}: segment {i} must be a 2-D array (n_descriptors, "
                    f"n_features), got shape {a.shape}."
                )

        R = _from_blocks(RaggedArray, X, input_name, check_set)
    else:
        raise TypeError(
            f"{input_name} must be a RaggedArray or a list of 2-D descriptor arrays, "
            f"got {type(X).__name__}."
        )
    if len(R) == 0:
        raise ValueError(f"{input_name}: found 0 segments; at least 1 is required.")
    if n_features is not None and R.n_columns != n_features and R.n_rows:
        i = int(np.flatnonzero(R.lengths)[0])
        raise ValueError(
            f"{input_name}: segment {i} has descriptors with {R.n_columns} features, "
            f"but {name} was fitted with {n_features} features."
        )
    bad = _first_bad_row(R, np.isfinite(R.data).all(axis=1)) if R.n_rows else None
    if bad is not None:
        i, row = bad
        raise ValueError(
            f"{input_name}: segment {i} has non-finite descriptor values "
            f"(descriptor {row}) for {name}."
        )
    return R


def _sq_dist(block, words, words_sq):
    d2 = np.einsum("ij,ij->i", block, block)[:, None] - 2.0 * (block @ words.T)
    d2 += words_sq[None, :]
    np.maximum(d2, 0.0, out=d2)
    return d2


def _encode_chunk(block, seg_ids, words_t, bias, soft):
    """Per-segment word sums for one chunk of descriptor rows.

    ``score = x . c_j - |c_j|^2 / 2`` (scaled by ``1 / sigma^2`` for soft
    assignment, folded into ``words_t`` and ``bias``) differs from
    ``-|x - c_j|^2 / 2`` by a per-descriptor constant, so its argmax is the
    nearest word and its softmax the Gaussian weights, without forming
    ``|x|^2`` or the distances. Returns the distinct segment ids of the chunk
    and their summed weights.
    """
    score = np.asarray(block, dtype=np.float64) @ words_t
    score += bias
    n_words = words_t.shape[1]
    starts = np.flatnonzero(np.r_[True, seg_ids[1:] != seg_ids[:-1]])
    segs = seg_ids[starts]
    if soft:
        # Gaussian weights normalised per descriptor, in the log domain
        score -= score.max(axis=1, keepdims=True)
        np.exp(score, out=score)
        score /= score.sum(axis=1, keepdims=True)
        sums = np.add.reduceat(score, starts, axis=0)
    else:
        word = np.argmax(score, axis=1)
        local = np.repeat(np.arange(starts.size), np.diff(np.r_[starts, seg_ids.size]))
        sums = (
            np.bincount(local * n_words + word, minlength=starts.size * n_words)
            .reshape(starts.size, n_words)
            .astype(np.float64)
        )
    return segs, sums


class BagOfFeaturesEncoder(SegmentInputMixin, TransformerMixin, BaseEstimator):
    """Encode each segment's set of local descriptors as a word histogram.

    A vocabulary of ``n_words`` visual words is learnt by mini-batch k-means
    on (a sample of) all training descriptors; each segment is then described
    by how its descriptors fall on the words: counts of nearest words
    (``assignment="hard"``) or Gaussian soft votes (``assignment="soft"``).
    This is the bag-of-features step of the thesis' Chapter 3 pipeline
    (:class:`~sklearn_mls.PFHExtractor` descriptors in, 2-D features out).

    Parameters
    ----------
    n_words : int, default=30
        Vocabulary size (number of k-means clusters).
    assignment : {"hard", "soft"}, default="hard"
        ``"hard"``: each descriptor votes 1 for its nearest word.
        ``"soft"``: descriptor ``x`` votes
        ``w_j = exp(-|x - c_j|^2 / (2 sigma^2)) / sum_l exp(-|x - c_l|^2 /
        (2 sigma^2))`` for every word ``c_j``, so its weights sum to 1
        (computed with the log-sum-exp shift, stable for any distance).
    sigma : float, default=None
        Bandwidth of the soft assignment. ``None`` resolves it in ``fit`` to
        the median distance from the sampled training descriptors to their
        nearest word (if that is 0, half the median distance between words;
        if that is 0 too, 1.0); the value used is ``sigma_``. Ignored for hard
        assignment (``sigma_`` is still set).
    normalize : {"l1", "l2"} or None, default="l1"
        Row normalisation of the histograms: ``"l1"`` gives word frequencies
        (rows sum to 1), ``"l2"`` unit Euclidean norm, ``None`` the raw
        (soft) counts.
    max_descriptors : int, default=100_000
        Cap on the number of descriptors the vocabulary is fitted on; above
        it, descriptors are sampled uniformly without replacement
        (``random_state``). Encoding always uses every descriptor.
    batch_size : int, default=4096
        Mini-batch size of :class:`~sklearn.cluster.MiniBatchKMeans`.
    n_init : int, default=3
        Number of k-means initialisations (the best inertia is kept).
    max_iter : int, default=100
        Maximum number of k-means passes over the sample.
    random_state : int, RandomState instance or None, default=None
        Controls the descriptor sample and the k-means initialisation.
    n_jobs : int, default=None
        Number of threads encoding descriptor chunks in parallel (joblib,
        threading backend; ``None`` means 1, ``-1`` all cores).
    verbose : int, default=0
        Show a progress bar over the encoding chunks.

    Attributes
    ----------
    vocabulary_ : ndarray of shape (n_words, `n_features_in_`)
        The visual words (k-means centres).
    kmeans_ : MiniBatchKMeans
        The fitted clustering.
    sigma_ : float
        The soft-assignment bandwidth used.
    n_features_in_ : int
        Number of columns of the descriptors seen in ``fit``.
    n_descriptors_fit_ : int
        Number of descriptors the vocabulary was fitted on.

    Notes
    -----
    - Input: per-segment descriptor sets (a :class:`~sklearn_mls.RaggedArray`,
      a list of 2-D arrays or a 1-D object array of 2-D arrays) with a common
      number of columns; output: a dense ``(n_segments, n_words)`` array.
    - A segment with **zero descriptors** (e.g. too few points for PFH) gets a
      row of zeros, whatever ``normalize`` is.
    - Encoding streams over chunks of descriptor rows (at most ``2**22``
      float64 cells of descriptors plus distances each), so memory does not
      grow with
      ``n_descriptors x n_words``; for inputs too large to hold at all,
      encode chunks of segments, e.g. ``np.vstack([enc.transform(d) for _, d
      in pfh.iter_transform(X)])`` with a fitted ``pfh = PFHExtractor()``.
    - The output does not depend on the order of descriptors within a segment
      (up to float round-off).

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls import BagOfFeaturesEncoder
    >>> rng = np.random.default_rng(0)
    >>> sets = [rng.normal(size=(n, 4)) for n in (30, 50, 0, 20)]
    >>> enc = BagOfFeaturesEncoder(n_words=5, random_state=0).fit(sets)
    >>> H = enc.transform(sets)
    >>> H.shape, np.allclose(H[[0, 1, 3]].sum(axis=1), 1.0), H[2].sum()
    ((4, 5), True, np.float64(0.0))
    >>> enc.get_feature_names_out()[:2].tolist()
    ['word_0', 'word_1']
    """

    _parameter_constraints = {
        "n_words": [Interval(numbers.Integral, 1, None, closed="left")],
        "assignment": [StrOptions({"hard", "soft"})],
        "sigma": [Interval(numbers.Real, 0, None, closed="neither"), None],
        "normalize": [StrOptions({"l1", "l2"}), None],
        "max_descriptors": [Interval(numbers.Integral, 1, None, closed="left")],
        "batch_size": [Interval(numbers.Integral, 1, None, closed="left")],
        "n_init": [Interval(numbers.Integral, 1, None, closed="left")],
        "max_iter": [Interval(numbers.Integral, 1, None, closed="left")],
        "random_state": ["random_state"],
        "n_jobs": N_JOBS,
        "verbose": ["verbose"],
    }

    # package conformance tags: the input are descriptor sets, not points
    _input_kind = "ragged"
    _segment_min_points = 0
    _segment_below_min = "handled"
    _segment_order_invariant = True
    _segment_translation_invariant = False
    _segment_rtol = 1e-9

    def __init__(
        self,
        n_words=30,
        *,
        assignment="hard",
        sigma=None,
        normalize="l1",
        max_descriptors=100_000,
        batch_size=4096,
        n_init=3,
        max_iter=100,
        random_state=None,
        n_jobs=None,
        verbose=0,
    ):
        self.n_words = n_words
        self.assignment = assignment
        self.sigma = sigma
        self.normalize = normalize
        self.max_descriptors = max_descriptors
        self.batch_size = batch_size
        self.n_init = n_init
        self.max_iter = max_iter
        self.random_state = random_state
        self.n_jobs = n_jobs
        self.verbose = verbose

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        """Learn the vocabulary from the descriptors of all segments.

        Parameters
        ----------
        X : RaggedArray or list of ndarray of shape (n_descriptors_i, n_features)
            Descriptor sets, one per segment.
        y : None
            Ignored.

        Returns
        -------
        self : BagOfFeaturesEncoder
        """
        R = check_descriptors(X, estimator=self)
        n_desc = R.n_rows
        if n_desc < self.n_words:
            raise ValueError(
                f"X has {n_desc} descriptors in all; at least n_words="
                f"{self.n_words} are needed to learn the vocabulary."
            )
        rng = check_random_state(self.random_state)
        if n_desc > self.max_descriptors:
            idx = np.sort(rng.choice(n_desc, size=self.max_descriptors, replace=False))
            sample = R.data[idx]
        else:
            sample = R.data
        sample = np.asarray(sample, dtype=np.float64)
        self.kmeans_ = MiniBatchKMeans(
            n_clusters=self.n_words,
            batch_size=self.batch_size,
            n_init=self.n_init,
            max_iter=self.max_iter,
            random_state=rng.randint(np.iinfo(np.int32).max),
        ).fit(sample)
        self.vocabulary_ = self.kmeans_.cluster_centers_.astype(np.float64)
        self.n_features_in_ = R.n_columns
        self.n_descriptors_fit_ = int(sample.shape[0])
        self.sigma_ = (
            float(self.sigma) if self.sigma is not None else self._auto_sigma(sample)
        )
        return self

    def _auto_sigma(self, sample):
        words = self.vocabulary_
        words_sq = np.einsum("ij,ij->i", words, words)
        step = max(1, _CHUNK_CELLS // (words.shape[0] + words.shape[1]))
        nearest = np.concatenate(
            [
                _sq_dist(sample[a : a + step], words, words_sq).min(axis=1)
                for a in range(0, sample.shape[0], step)
            ]
        )
        sigma = float(np.median(np.sqrt(nearest)))
        if sigma > 0:
            return sigma
        if words.shape[0] > 1:
            dw = np.sqrt(_sq_dist(words, words, words_sq))
            dw = dw[np.triu_indices(words.shape[0], 1)]
            dw = dw[dw > 0]
            if dw.size:
                return float(np.median(dw) / 2)
        return 1.0

    def transform(self, X):
        """Encode each segment's descriptors as a word histogram.

        Parameters
        ----------
        X : RaggedArray or list of ndarray of shape (n_descriptors_i, n_features)
            Descriptor sets, one per segment (empty sets allowed).

        Returns
        -------
        H : ndarray of shape (n_segments, n_words)
        """
        check_is_fitted(self, "vocabulary_")
        R = check_descriptors(X, estimator=self, n_features=self.n_features_in_)
        words = self.vocabulary_
        n_words = words.shape[0]
        soft = self.assignment == "soft"
        scale = 1.0 / self.sigma_**2 if soft else 1.0
        words_t = np.ascontiguousarray(words.T) * scale
        bias = -0.5 * scale * np.einsum("ij,ij->i", words, words)
        out = np.zeros((len(R), n_words), dtype=np.float64)
        n_desc = R.n_rows
        if n_desc:
            seg_ids = R.row_ids()
            step = max(1, _CHUNK_CELLS // (n_words + words.shape[1]))
            bounds = range(0, n_desc, step)
            jobs = (
                delayed(_encode_chunk)(
                    R.data[a : a + step],
                    seg_ids[a : a + step],
                    words_t,
                    bias,
                    soft,
                )
                for a in progress(
                    bounds, verbose=self.verbose, desc="BoF encode", total=len(bounds)
                )
            )
            n_jobs = 1 if len(bounds) == 1 else self.n_jobs
            for segs, sums in Parallel(
                n_jobs=n_jobs, prefer="threads", return_as="generator"
            )(jobs):
                # segment ids are distinct within a chunk: plain fancy += is exact
                out[segs] += sums
        if self.normalize is not None:
            if self.normalize == "l1":
                norm = out.sum(axis=1, keepdims=True)
            else:
                norm = np.sqrt(np.einsum("ij,ij->i", out, out))[:, None]
            np.divide(out, norm, out=out, where=norm > 0)
        return out

    def get_feature_names_out(self, input_features=None):
        """Output feature names: ``word_0, ..., word_{n_words - 1}``.

        Parameters
        ----------
        input_features : None
            Ignored (the output columns are words, not input columns).

        Returns
        -------
        feature_names_out : ndarray of str objects
        """
        check_is_fitted(self, "vocabulary_")
        return np.asarray(
            [f"word_{i}" for i in range(self.vocabulary_.shape[0])], dtype=object
        )

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.two_d_array = False
        tags.requires_fit = True
        tags.transformer_tags.preserves_dtype = ["float64"]
        return tags
