"""Views: `a2f takes` and `a2f show`, a workspace's takes read from their records alone."""
