<?xml version="1.0" encoding="UTF-8"?>
<!-- Two lanes of aidm's lane width (3.65 m, aidm.world.geometry.LANE_WIDTH), one way (east). -->
<edges>
    <edge id="road" from="west" to="east" numLanes="2" width="3.65" speed="40.0" spreadType="right"/>
</edges>
