# A GitHub Actions workflow that tests MAVLink code against the simulated vehicle, on a fresh
# runner, with the README's install: copy it to .github/workflows/ of a repository that holds
# ftc-sitl (or set FTC_SITL to where your CI gets it from) and your tests (here: the README's
# example, docs/examples/).
name: mavlink-tests
on: [push, pull_request]
jobs:
  sitl:
    runs-on: ubuntu-22.04
    timeout-minutes: 30
    env:
      FTC_SITL: .  # a path or a pip URL of ftc-sitl
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: install (the README's first command, then the test's own needs)
        run: |
          python3 -m venv .venv && . .venv/bin/activate && pip install -e "$FTC_SITL"
          pip install "mavsdk>=4.1,<5" pytest pytest-xdist
      - name: the tests, each vehicle on its own ports, several at once
        run: |
          . .venv/bin/activate
          python -m pytest -q -n 2 docs/examples --ftc-keep-logs=ftc-logs
      - name: the vehicles' logs (tlog, ULog, both processes'), kept on failure
        if: failure()
        uses: actions/upload-artifact@v4
        with:
          name: ftc-logs
          path: ftc-logs/
