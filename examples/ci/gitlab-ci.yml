# A GitLab CI job that runs the project's scenarios as CI checks; GitLab shows the JUnit report in the
# merge request. Include it from .gitlab-ci.yml, or copy the job there.
twin-check:
  image: python:3.11
  script:
    - python -m pip install -e .
    - twin check scenarios/ --junit twin-check.xml --out recordings/check
  artifacts:
    when: always
    reports:
      junit: twin-check.xml
    paths: [recordings/check]
