<?xml version="1.0" encoding="UTF-8"?>
<!-- A straight two-lane road (aidm's front-to-rear road): 1000 m from west to east.
     Built into a .net.xml with netconvert at run time (aidm.integrations.sumo_scenarios). -->
<nodes>
    <node id="west" x="0.0" y="0.0" type="priority"/>
    <node id="east" x="1000.0" y="0.0" type="priority"/>
</nodes>
