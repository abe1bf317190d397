"""The edge that reads the project's files: configuration and scenario YAML, the event journal.

Configuration and scenario files are read bounded and judged before they are opened
(:mod:`supervisor.files.bounded_read`); YAML is parsed here (:mod:`supervisor.files.yaml_reader`)
into plain values with the line of every key, which the config layer validates without touching a
file. The journal's readers are :mod:`supervisor.files.journal`.
"""
