# redocly lint's configuration for the openapi_lint test: the recommended ruleset as shipped,
# nothing switched off; warnings fail the test as errors do (it checks for a clean run).
extends:
  - recommended
