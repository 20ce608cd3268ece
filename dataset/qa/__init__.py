"""QA: the gates an aligned take must pass before it is trained on, the `qa` stage, and accepting a take through them."""
