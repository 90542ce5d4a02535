<?xml version="1.0"?>
<package format="2">
  <name>precise_insert</name>
  <version>0.1.0</version>
  <description>
    Robot models (6-axis micro-assembly stage, 7-DOF Panda-like arm) shipped
    with the precise_insert toolbox. Parametric parts (pegs, holes) are
    generated into a cache directory, not into this package.
  </description>
  <maintainer email="precise-insert@example.invalid">precise_insert developers</maintainer>
  <license>BSD-3-Clause</license>
</package>
