<?xml version="1.0" encoding="UTF-8"?>
<!-- A road a person drew by hand: 80 km/h to the town sign at 300 m, 50 km/h after it, an all-way
     stop at 643 m with a crossing street, and 120 m of street beyond it. -->
<nodes>
  <node id="farm_gate" x="0.0" y="0.0" type="dead_end"/>
  <node id="town_sign" x="300.0" y="0.0" type="priority"/>
  <node id="crossroads" x="643.0" y="0.0" type="allway_stop"/>
  <node id="church" x="763.0" y="0.0" type="dead_end"/>
  <node id="mill" x="643.0" y="60.0"/>
  <node id="school" x="643.0" y="-60.0"/>
</nodes>
