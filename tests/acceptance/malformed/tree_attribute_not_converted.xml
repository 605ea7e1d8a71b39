<?xml version="1.0"?>
<root BTCPP_format="4" main_tree_to_execute="object_naming">
  <BehaviorTree ID="object_naming">
    <OneShot name="once" policy="whenever">
    <TCGSelector name="tcg">
      <NaoAction name="COMMAND"/>
      <NaoAction name="PROMPT"/>
      <NaoAction name="REWARD"/>
      <NaoAction name="ABORT"/>
    </TCGSelector>
    </OneShot>
  </BehaviorTree>
</root>
