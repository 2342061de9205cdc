# Example GitHub Actions workflow: validate the bundled models on every push against the
# committed baseline, and keep the recordings, plots and summary as an artifact (also when a
# verdict fails).
name: sim-validate
on: [push, pull_request]
jobs:
  validate:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      # Exit 1 when a verdict fails, and also when an error grew past the committed
      # baseline's factor, a verdict flipped or a model is missing (README, "The baseline").
      - name: Install and validate the bundled models against their baseline
        run: pip install -e . && sim-validate run --baseline baselines/bundled.json
      - name: Tests
        run: pip install -e '.[test]' && python -m pytest -q
      # One JUnit test case per model, chain and verdict (the pytest plugin): a failed
      # verdict's case carries its cause and what to change.
      - name: Models as test cases
        run: python -m pytest -p no:cacheprovider --sim-validate mjcf/*.xml --sim-validate-out logs/pytest --junitxml=logs/models.xml
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: sim-validate-logs
          path: logs/
      - uses: mikepenz/action-junit-report@v4
        if: always()
        with:
          report_paths: logs/models.xml
