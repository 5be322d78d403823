# Weekly (and on demand) run of the tests against the newest releases the dependency ranges
# allow, to catch upstream renames and breaks early. CI proper uses constraints.txt.
name: latest-versions
on:
  schedule:
    - cron: "17 4 * * 1"
  workflow_dispatch:
jobs:
  latest:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - run: bash .ci/latest
        env:
          TORCH_INDEX: https://download.pytorch.org/whl/cpu
