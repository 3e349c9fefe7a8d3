"""A small spec the tests share: a type-1 servo under PI control."""

SMALL = {
    # A type-1 servo with an uncertain gain and time constant, PI control, robust stability and
    # a sensitivity bound: small enough to solve in about a second.
    "name": "servo-pi",
    "parameters": {"K": {"min": 1, "max": 4, "nominal": 2}, "tau": {"min": 0.05, "max": 0.2, "nominal": 0.1}},
    "tunables": {"Kp": {"min": 0, "max": 50}, "Ki": {"min": 0, "max": 200}},
    "blocks": {"P": "K/(s*(tau*s + 1))", "C": "(Kp*s + Ki)/s", "L": "C*P", "T": "L/(1 + L)", "S": "1/(1 + L)"},
    "specs": [
        {"name": "robust_stability", "kind": "upper", "expr": "T", "bound": 1.3, "omega": {"min": 0.1, "max": 100}},
        {"name": "sensitivity", "kind": "upper", "expr": "S", "bound": "2*s/(s + 3)", "omega": {"min": 0.1, "max": 100}},
    ],
    "objective": "Kp",
    "reference_designs": {"guess": {"Kp": 5, "Ki": 5}},
    "check": {"random_members": 300},
}
