"""Numbers transcribed from the paper (Onuma, Faloutsos, Hodgins, CMU-CS-07-164), to show results beside them.

The paper classifies 226 CMU takes of 12 actions (Figure 6) with a leave-one-out 1-NN classifier; every
percentage below is a count out of 226 (e.g. 2.21% = 5 of 226).
"""

from __future__ import annotations

__all__ = [
    "PAPER_ERRORS",
    "PAPER_N",
    "PAPER_CLASSES",
    "PAPER_CONFUSION",
    "PAPER_3PCA_ERROR",
    "PAPER_PCA_PRESERVED",
    "PAPER_BEST",
    "PAPER_OUTLIERS",
    "paper_caveat",
]

#: Takes the paper evaluated.
PAPER_N = 226

#: The paper's best feature set (Table 3, in bold).
PAPER_BEST = "61-LOG-cons-nqua-norm"

#: % leave-one-out 1-NN error of every feature set, Tables 1-4 of the paper, in table order.
PAPER_ERRORS: dict[str, float] = {
    # Table 1
    "3-LOG-cons-nqua-norm": 16.37,
    "3-LOG-est-nqua-norm": 11.50,
    "3-LIN-cons-nqua-norm": 22.57,
    "3-LIN-est-nqua-norm": 16.81,
    "3-LOG-cons-qua-norm": 19.47,
    "3-LOG-est-qua-norm": 15.93,
    "3-LIN-cons-qua-norm": 21.68,
    "3-LIN-est-qua-norm": 22.12,
    "3-LOG-cons-nqua-unnorm": 16.37,
    "3-LOG-est-nqua-unnorm": 11.95,
    "3-LIN-cons-nqua-unnorm": 29.20,
    "3-LIN-est-nqua-unnorm": 37.17,
    "3-LOG-cons-qua-unnorm": 21.68,
    "3-LOG-est-qua-unnorm": 16.37,
    "3-LIN-cons-qua-unnorm": 34.96,
    "3-LIN-est-qua-unnorm": 29.20,
    "4-LOG-cons-nqua-norm": 15.49,
    "4-LOG-est-nqua-norm": 10.62,
    "4-LIN-cons-nqua-norm": 20.80,
    "4-LIN-est-nqua-norm": 17.70,
    "4-LOG-cons-qua-norm": 15.04,
    "4-LOG-est-qua-norm": 14.60,
    "4-LIN-cons-qua-norm": 23.45,
    "4-LIN-est-qua-norm": 20.80,
    "4-LOG-cons-nqua-unnorm": 13.27,
    "4-LOG-est-nqua-unnorm": 9.73,
    "4-LIN-cons-nqua-unnorm": 29.20,
    "4-LIN-est-nqua-unnorm": 37.17,
    "4-LOG-cons-qua-unnorm": 15.49,
    "4-LOG-est-qua-unnorm": 12.83,
    "4-LIN-cons-qua-unnorm": 34.51,
    "4-LIN-est-qua-unnorm": 29.65,
    # Table 2
    "29-LOG-cons-nqua-norm": 4.87,
    "29-LOG-est-nqua-norm": 4.42,
    "29-LIN-cons-nqua-norm": 8.85,
    "29-LIN-est-nqua-norm": 5.31,
    "29-LOG-cons-qua-norm": 4.42,
    "29-LOG-est-qua-norm": 5.31,
    "29-LIN-cons-qua-norm": 7.52,
    "29-LIN-est-qua-norm": 4.42,
    "29-LOG-cons-nqua-unnorm": 3.98,
    "29-LOG-est-nqua-unnorm": 3.98,
    "29-LIN-cons-nqua-unnorm": 8.85,
    "29-LIN-est-nqua-unnorm": 15.04,
    "29-LOG-cons-qua-unnorm": 4.87,
    "29-LOG-est-qua-unnorm": 5.31,
    "29-LIN-cons-qua-unnorm": 9.29,
    "29-LIN-est-qua-unnorm": 10.62,
    "31-LOG-cons-nqua-norm": 3.10,
    "31-LOG-est-nqua-norm": 3.10,
    "31-LIN-cons-nqua-norm": 6.19,
    "31-LIN-est-nqua-norm": 4.42,
    "31-LOG-cons-qua-norm": 3.10,
    "31-LOG-est-qua-norm": 3.98,
    "31-LIN-cons-qua-norm": 6.64,
    "31-LIN-est-qua-norm": 3.98,
    "31-LOG-cons-nqua-unnorm": 4.87,
    "31-LOG-est-nqua-unnorm": 3.54,
    "31-LIN-cons-nqua-unnorm": 11.95,
    "31-LIN-est-nqua-unnorm": 15.04,
    "31-LOG-cons-qua-unnorm": 3.98,
    "31-LOG-est-qua-unnorm": 3.10,
    "31-LIN-cons-qua-unnorm": 12.39,
    "31-LIN-est-qua-unnorm": 11.95,
    # Table 3
    "59-LOG-cons-nqua-norm": 3.54,
    "59-LOG-est-nqua-norm": 3.10,
    "59-LIN-cons-nqua-norm": 5.75,
    "59-LIN-est-nqua-norm": 4.87,
    "59-LOG-cons-qua-norm": 4.42,
    "59-LOG-est-qua-norm": 2.65,
    "59-LIN-cons-qua-norm": 5.75,
    "59-LIN-est-qua-norm": 4.42,
    "59-LOG-cons-nqua-unnorm": 3.98,
    "59-LOG-est-nqua-unnorm": 3.54,
    "59-LIN-cons-nqua-unnorm": 7.96,
    "59-LIN-est-nqua-unnorm": 13.27,
    "59-LOG-cons-qua-unnorm": 4.42,
    "59-LOG-est-qua-unnorm": 3.54,
    "59-LIN-cons-qua-unnorm": 10.62,
    "59-LIN-est-qua-unnorm": 4.87,
    "61-LOG-cons-nqua-norm": 2.21,
    "61-LOG-est-nqua-norm": 2.65,
    "61-LIN-cons-nqua-norm": 3.98,
    "61-LIN-est-nqua-norm": 4.42,
    "61-LOG-cons-qua-norm": 3.54,
    "61-LOG-est-qua-norm": 2.65,
    "61-LIN-cons-qua-norm": 4.87,
    "61-LIN-est-qua-norm": 3.98,
    "61-LOG-cons-nqua-unnorm": 3.10,
    "61-LOG-est-nqua-unnorm": 2.65,
    "61-LIN-cons-nqua-unnorm": 13.27,
    "61-LIN-est-nqua-unnorm": 16.37,
    "61-LOG-cons-qua-unnorm": 2.65,
    "61-LOG-est-qua-unnorm": 2.65,
    "61-LIN-cons-qua-unnorm": 13.72,
    "61-LIN-est-qua-unnorm": 12.39,
    # Table 4
    "62-LOG-cons-nqua-norm": 2.21,
    "62-LOG-est-nqua-norm": 2.65,
    "62-LIN-cons-nqua-norm": 4.87,
    "62-LIN-est-nqua-norm": 4.42,
    "62-LOG-cons-qua-norm": 3.54,
    "62-LOG-est-qua-norm": 2.65,
    "62-LIN-cons-qua-norm": 4.87,
    "62-LIN-est-qua-norm": 3.54,
    "62-LOG-cons-nqua-unnorm": 3.10,
    "62-LOG-est-nqua-unnorm": 3.10,
    "62-LIN-cons-nqua-unnorm": 12.83,
    "62-LIN-est-nqua-unnorm": 15.49,
    "62-LOG-cons-qua-unnorm": 3.10,
    "62-LOG-est-qua-unnorm": 3.54,
    "62-LIN-cons-qua-unnorm": 14.60,
    "62-LIN-est-qua-unnorm": 12.83,
    "62-POS-norm": 5.75,
    "62-POS-unnorm": 20.80,
}

#: The 12 actions of Figure 6 (code -> name).
PAPER_CLASSES: dict[str, str] = {
    "A01": "Walking",
    "A02": "Walking slowly",
    "A03": "Walking on uneven terrain",
    "A04": "Running",
    "A05": "Climbing frames",
    "A06": "Kicking",
    "A07": "Golf (Swing)",
    "A08": "Golf (Putt)",
    "A09": "Dancing (Ballet)",
    "A10": "Dancing (Salsa)",
    "A11": "Jumping",
    "A12": "Boxing",
}

#: Figure 6, the confusion matrix of 61-LOG-cons-nqua-norm: true code -> {predicted code: count}
#: (cells left empty in the paper are 0 and not listed).
PAPER_CONFUSION: dict[str, dict[str, int]] = {
    "A01": {"A01": 44, "A02": 1, "A03": 2},
    "A02": {"A01": 2, "A02": 2},
    "A03": {"A03": 38},
    "A04": {"A04": 20},
    "A05": {"A05": 12},
    "A06": {"A06": 6},
    "A07": {"A07": 10},
    "A08": {"A08": 5},
    "A09": {"A09": 16},
    "A10": {"A10": 30},
    "A11": {"A11": 29},
    "A12": {"A12": 9},
}

#: % error of the first 3 principal components of 61-LOG-cons-nqua-norm (section 4.2, Figure 7).
PAPER_3PCA_ERROR = 15.49

#: Fewest principal components of 61-LOG-cons-nqua-norm that keep its accuracy (section 4.1).
PAPER_PCA_PRESERVED = 18

#: The takes the paper found noisy through Figure 1 (CMU trial names), shown for comparison only:
#: nothing in this package looks them up.
PAPER_OUTLIERS: tuple[str, ...] = ("05_06", "05_08")


def paper_caveat(n: int, classes: int) -> str | None:
    """What a "paper: X%" comparison must say when the data are not the paper's, else ``None``.

    ``n`` labelled takes of ``classes`` classes here, against the paper's 226 of 12.

    >>> paper_caveat(39, 4)
    'not like for like: 39 takes of 4 classes here, the paper has 226 takes of 12'
    >>> paper_caveat(226, 12) is None
    True
    """
    if int(n) == PAPER_N and int(classes) == len(PAPER_CLASSES):
        return None
    here = f"{n} takes of {classes} classes here"
    return f"not like for like: {here}, the paper has {PAPER_N} takes of {len(PAPER_CLASSES)}"
