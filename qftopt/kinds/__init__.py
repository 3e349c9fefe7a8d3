"""Spec kinds: what each kind of specification means, in one place per kind."""
