# A GitHub Actions workflow that runs the project's scenarios as CI checks and shows the expectations in
# the pull request's test view. Copy it to .github/workflows/twin-check.yml.
name: twin check
on: [push, pull_request]
jobs:
  scenarios:
    runs-on: ubuntu-24.04
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with: {python-version: "3.11"}
      - name: install
        run: python -m pip install -e .
      - name: check the scenarios
        run: twin check scenarios/ --junit twin-check.xml --out recordings/check
      - name: test report
        if: always()
        uses: mikepenz/action-junit-report@v4
        with: {report_paths: twin-check.xml}
