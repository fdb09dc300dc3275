"""The paper's reported figures, quoted for side-by-side tables (never used to compute anything).

Source: ../shared/paper (LaTeX), Tables I-III and §6 text. Values are (mean, std) across
households; F1 is in [0, 1], the others in percent.
"""

TABLE2 = {  # method -> user -> metric -> (mean, std)
    "slatepro": {"llm": {"net_saved_pct": (2.1, 7.5), "perturbed_pct": (18.1, 3.1), "f1": (0.216, 0.034)},
                 "scripted": {"net_saved_pct": (16.6, 3.0), "perturbed_pct": (11.8, 1.4), "f1": (0.264, 0.043)}},
    "streak": {"llm": {"net_saved_pct": (-159.9, 50.3), "perturbed_pct": (10.6, 10.8), "f1": (0.002, 0.001)},
               "scripted": {"net_saved_pct": (20.3, 7.3), "perturbed_pct": (48.3, 19.0), "f1": (0.296, 0.105)}},
    "plain-llm": {"llm": {"net_saved_pct": (-174.5, 26.5), "perturbed_pct": (62.1, 4.5), "f1": (0.076, 0.022)},
                  "scripted": {"net_saved_pct": (19.5, 4.8), "perturbed_pct": (25.2, 0.8), "f1": (0.310, 0.064)}},
    "gap": {"llm": {"net_saved_pct": (17.7, 1.1), "perturbed_pct": (11.7, 1.9), "f1": (0.388, 0.007)},
            "scripted": {"net_saved_pct": (30.8, 1.8), "perturbed_pct": (10.1, 0.8), "f1": (0.452, 0.024)}},
    "oracle": {"llm": {"net_saved_pct": (44.4, 1.6), "perturbed_pct": (8.2, 1.1), "f1": (0.617, 0.015)},
               "scripted": {"net_saved_pct": (51.3, 0.0), "perturbed_pct": (8.8, 1.9), "f1": (0.651, 0.006)}},
}

TABLE1 = {  # method -> {"offline": F1, "llm": F1, "scripted": F1}
    "slatepro": {"offline": 0.634, "llm": 0.216, "scripted": 0.264},
    "streak": {"offline": 0.677, "llm": 0.002, "scripted": 0.296},
}

TABLE3 = {  # method -> setting -> metric -> (mean, std); scripted user
    "slatepro": {"test_only": {"net_saved_pct": (24.2, 5.4), "perturbed_pct": (10.8, 3.0), "f1": (0.345, 0.071)},
                 "training": {"net_saved_pct": (16.6, 3.0), "perturbed_pct": (11.8, 1.4), "f1": (0.264, 0.043)}},
    "streak": {"test_only": {"net_saved_pct": (0.4, 0.6), "perturbed_pct": (66.3, 57.4), "f1": (0.009, 0.015)},
               "training": {"net_saved_pct": (20.3, 7.3), "perturbed_pct": (48.3, 19.0), "f1": (0.296, 0.105)}},
    "gap": {"test_only": {"net_saved_pct": (36.1, 1.8), "perturbed_pct": (16.0, 0.7), "f1": (0.496, 0.022)},
            "training": {"net_saved_pct": (30.8, 1.8), "perturbed_pct": (10.1, 0.8), "f1": (0.452, 0.024)}},
}

GAP_SPLIT = {  # user -> share of future-goal moves, precision current, precision future
    "scripted": {"future_share": 0.328, "precision_current": 0.80, "precision_future": 0.64},
    "llm": {"future_share": 0.253, "precision_current": 0.62, "precision_future": 0.53},
}

ACCEPTED_ONLY = {"net_saved_pct_delta": -14.3, "perturbed_pct_delta": +19.1}  # scripted user, vs main

C_THRESH = 0.1  # the paper's choice: "saves the most user actions with relatively few perturbed actions"
