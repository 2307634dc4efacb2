"""tensiongym's Python client. So far it holds only ``protocol``, the
mirror of the server's wire headers; the gymnasium environments, the SB3
vector env and the CLI are still to come (issue 7)."""
