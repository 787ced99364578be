<?xml version="1.0" encoding="UTF-8"?>
<!-- Three lanes of 3.65 m, 33.33 m/s (120 km/h) limit, one way (east). -->
<edges>
    <edge id="m1" from="west" to="mid" numLanes="3" width="3.65" speed="33.33" spreadType="right"/>
    <edge id="m2" from="mid" to="east" numLanes="3" width="3.65" speed="33.33" spreadType="right"/>
</edges>
