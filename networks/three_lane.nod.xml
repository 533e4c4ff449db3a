<?xml version="1.0" encoding="UTF-8"?>
<!-- A three-lane straight road at the testbed's scale: 10 m long. -->
<nodes>
    <node id="start" x="0.0" y="0.0"/>
    <node id="end" x="10.0" y="0.0"/>
</nodes>
