<?xml version="1.0" encoding="UTF-8"?>
<!-- A straight three-lane motorway: 3000 m from west to east, in two collinear edges joined
     at a node (the driver's frame continues across the junction's straight internal lanes). -->
<nodes>
    <node id="west" x="0.0" y="0.0" type="priority"/>
    <node id="mid" x="1500.0" y="0.0" type="priority"/>
    <node id="east" x="3000.0" y="0.0" type="priority"/>
</nodes>
