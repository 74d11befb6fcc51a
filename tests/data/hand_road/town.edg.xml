<?xml version="1.0" encoding="UTF-8"?>
<edges>
  <edge id="country_lane" from="farm_gate" to="town_sign" numLanes="1" speed="22.2222"/>
  <edge id="high_street" from="town_sign" to="crossroads" numLanes="1" speed="13.8889"/>
  <edge id="church_row" from="crossroads" to="church" numLanes="1" speed="13.8889"/>
  <edge id="mill_road" from="mill" to="crossroads" numLanes="1" speed="13.8889"/>
  <edge id="school_road" from="crossroads" to="school" numLanes="1" speed="13.8889"/>
</edges>
